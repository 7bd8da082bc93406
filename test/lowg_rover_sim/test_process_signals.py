"""The signal helper (lowg_rover_sim.base.process_signals): a handler for a block, the previous
one restored after it; only over the handlers named; nothing outside the main thread."""
import signal
import threading

import pytest

from lowg_rover_sim.base.process_signals import die_with_parent, handling


def test_handling_installs_for_the_block_and_restores_after_an_error():
    def mine(signum, frame):
        pass

    before = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    with pytest.raises(RuntimeError):
        with handling(mine) as taken:
            assert taken == (signal.SIGINT, signal.SIGTERM)
            assert signal.getsignal(signal.SIGINT) is mine
            assert signal.getsignal(signal.SIGTERM) is mine
            raise RuntimeError
    assert {s: signal.getsignal(s) for s in before} == before


def test_only_over_leaves_an_ignored_signal_alone():
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        with handling(print, (signal.SIGINT,),
                      only_over=(signal.default_int_handler,)) as taken:
            assert taken == () and signal.getsignal(signal.SIGINT) is signal.SIG_IGN
    finally:
        signal.signal(signal.SIGINT, previous)


def test_outside_the_main_thread_nothing_is_installed():
    seen = []

    def body():
        with handling(print) as taken:
            seen.append(taken)

    thread = threading.Thread(target=body)
    thread.start()
    thread.join()
    assert seen == [()]


def test_die_with_parent_answers_whether_it_was_set():
    assert die_with_parent(0) in (True, False)  # 0: clears the death signal again
