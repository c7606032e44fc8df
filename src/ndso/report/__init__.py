"""The report stage: reproduce the paper, judge its claims, draw figures and tables, write HTML and views."""
