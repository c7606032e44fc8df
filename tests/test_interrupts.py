"""Ctrl-C while worker processes start: held in the command, pending in a starting worker."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import pytest

from ndso._interrupts import stops_held

pytestmark = pytest.mark.skipif(not hasattr(signal, "pthread_sigmask"), reason="no signal masks here")

SIGINT_BIT = 1 << (signal.SIGINT - 1)


def _blocked_mask(status: str) -> int:
    line = next(ln for ln in status.splitlines() if ln.startswith("SigBlk:"))
    return int(line.split()[1], 16)


def test_a_ctrl_c_inside_is_held_and_raised_on_leaving():
    reached_end = False
    with pytest.raises(KeyboardInterrupt):
        with stops_held():
            os.kill(os.getpid(), signal.SIGINT)
            for _ in range(1000):  # bytecodes run: a SIGINT not held would be raised here
                pass
            reached_end = True
    assert reached_end
    assert not _blocked_mask(open("/proc/self/status").read()) & SIGINT_BIT  # the mask is as before


def test_nothing_is_raised_without_a_ctrl_c():
    with stops_held():
        pass
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


def test_a_process_started_inside_starts_with_sigint_blocked():
    code = "print(open('/proc/self/status').read())"
    with stops_held():
        inside = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    outside = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert _blocked_mask(inside) & SIGINT_BIT
    assert not _blocked_mask(outside) & SIGINT_BIT


def test_a_worker_that_took_ctrl_c_while_starting_ends_quietly_at_its_set_up():
    """What a reproduce worker does: a SIGINT pending since its start ends it, exit 130, no traceback."""
    code = ("import os, signal\n"
            "os.kill(os.getpid(), signal.SIGINT)\n"  # held: the worker is still importing
            "from ndso.report.reproduce import _worker_quiet_on_interrupt\n"
            "_worker_quiet_on_interrupt(os.getppid())\n"
            "print('survived')\n")  # fmt: skip
    with stops_held():
        proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 130, proc.stderr
    assert proc.stdout == "" and proc.stderr == ""


def test_outside_the_main_thread_the_block_runs_as_it_is():
    """``ndso.reproduce(jobs=2)`` from a worker thread (a server, a GUI): nothing raised, no mask left."""
    import threading

    seen = []

    def body():
        with stops_held():
            seen.append("ran")
        seen.append(_blocked_mask(open(f"/proc/self/task/{threading.get_native_id()}/status").read()) & SIGINT_BIT)

    thread = threading.Thread(target=body)
    thread.start()
    thread.join()
    assert seen == ["ran", 0]


def test_an_ignored_sigint_stays_ignored_in_the_command_and_its_workers():
    """Started in the background by a non-interactive shell (SIGINT ignored, inherited): Ctrl-C meant
    for the shell's foreground job neither stops the command nor ends its workers."""
    code = ("import os, signal\n"
            "from ndso._interrupts import stops_held\n"
            "from ndso.report.reproduce import _worker_quiet_on_interrupt\n"
            "with stops_held():\n"
            "    os.kill(os.getpid(), signal.SIGINT)\n"
            "_worker_quiet_on_interrupt(os.getppid())\n"
            "os.kill(os.getpid(), signal.SIGINT)\n"
            "print('survived')\n")  # fmt: skip
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120,
                          preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_IGN))  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout == "survived\n" and proc.stderr == ""


def test_a_worker_ends_with_its_command_even_one_killed_outright(tmp_path):
    """A reproduce worker whose command is SIGKILLed does not live on alone (holding the caller's pipes)."""
    code = ("import os, subprocess, sys, time\n"
            "child = subprocess.Popen([sys.executable, '-c', 'import os, time\\n"
            "from ndso.report.reproduce import _worker_quiet_on_interrupt\\n"
            "_worker_quiet_on_interrupt(os.getppid())\\n"
            "print(os.getpid(), flush=True)\\n"
            "time.sleep(60)'], stdout=subprocess.PIPE, text=True)\n"
            "print(child.stdout.readline().strip(), flush=True)\n"
            "time.sleep(60)\n")  # fmt: skip
    middle = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    worker = int(middle.stdout.readline())
    middle.kill()
    middle.wait()
    deadline = time.monotonic() + 20
    while time.monotonic() < deadline and _alive(worker):
        time.sleep(0.05)
    assert not _alive(worker)


def _alive(pid: int) -> bool:
    try:
        state = open(f"/proc/{pid}/stat").read().rsplit(")", 1)[1].split()[0]
    except FileNotFoundError:
        return False
    return state != "Z"


def test_the_commands_sigterm_is_held_too_and_raised_as_terminated_on_leaving():
    """Where SIGTERM stops the command (``stop_on_sigterm``), it is held while workers start, like Ctrl-C:
    a process started meanwhile starts with it blocked, and it is raised once the block is left."""
    code = ("import os, signal, subprocess, sys\n"
            "from ndso._interrupts import Terminated, stop_on_sigterm, stops_held, was_terminated\n"
            "stop_on_sigterm()\n"
            "try:\n"
            "    with stops_held():\n"
            "        os.kill(os.getpid(), signal.SIGTERM)\n"
            "        st = subprocess.run([sys.executable, '-c', \"print(open('/proc/self/status').read())\"],\n"
            "                            capture_output=True, text=True).stdout\n"
            "        blk = int(next(ln for ln in st.splitlines() if ln.startswith('SigBlk:')).split()[1], 16)\n"
            "        print('held in the child', bool(blk & (1 << (signal.SIGTERM - 1))))\n"
            "        print('the block ran on')\n"
            "except Terminated:\n"
            "    print('terminated', was_terminated())\n")  # fmt: skip
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.splitlines() == ["held in the child True", "the block ran on", "terminated True"]
