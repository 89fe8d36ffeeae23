"""Davis et al. 2007 response-time analysis on hand-computed message sets."""

from __future__ import annotations

from canbus.response_time import CanMessage, analyse, utilisation

MS = 1_000_000
TAU = 1_000  # 1 µs bit time (1 Mbit/s)


def _by_name(results):
    return {r.name: r for r in results}


def test_davis_2007_example_where_the_q0_analysis_is_optimistic():
    # Section 3 of the paper: three messages of 1 ms each, periods 2.5, 3.5, 3.5 ms. With C's deadline at 3.4 ms
    # the original analysis (first instance only) says 3 ms: schedulable. The second instance of C in the
    # level-C busy period (7 ms long, two instances) really takes 3.5 ms: the revised analysis finds the miss.
    messages = [
        CanMessage("A", 1, 1 * MS, 2_500_000, 2_500_000),
        CanMessage("B", 2, 1 * MS, 3_500_000, 3_500_000),
        CanMessage("C", 3, 1 * MS, 3_500_000, 3_400_000),
    ]
    original = _by_name(analyse(messages, TAU, original=True))
    revised = _by_name(analyse(messages, TAU))
    assert original["C"].response_ns == 3 * MS and original["C"].schedulable
    assert revised["C"].busy_period_ns == 7 * MS and revised["C"].instances == 2
    assert revised["C"].response_ns == 3_500_000 and not revised["C"].schedulable
    # hand computation for A and B: A is blocked by one lower-priority frame, B by C and delayed by A once
    assert revised["A"].blocking_ns == 1 * MS and revised["A"].response_ns == 2 * MS
    assert revised["B"].response_ns == 3 * MS


def test_hand_computed_three_message_set_with_jitter():
    # C = 135 µs frames at 1 Mbit/s; hp interference includes the bit time τ and the jitter J of hp messages
    c = 135_000
    messages = [
        CanMessage("sync", 0x80, 75_000, 2 * MS, 2 * MS),
        CanMessage("sp", 0x100, c, 2 * MS, 2 * MS, jitter_ns=400_000),
        CanMessage("fb", 0x180, c, 2 * MS, 2 * MS),
    ]
    results = _by_name(analyse(messages, TAU))
    # sync: blocked by one 135 µs frame, then sent: 135 + 75
    assert results["sync"].response_ns == 135_000 + 75_000
    # sp: J + B + sync + C = 400 + 135 + 75 + 135
    assert results["sp"].response_ns == 400_000 + 135_000 + 75_000 + 135_000
    # fb: no blocking (lowest), sync and sp once each, then itself
    assert results["fb"].blocking_ns == 0 and results["fb"].response_ns == 75_000 + 135_000 + 135_000
    assert all(r.schedulable for r in results.values())


def test_an_overloaded_bus_has_no_bounded_response_time():
    messages = [CanMessage(f"m{i}", i, 600_000, 2 * MS, 2 * MS) for i in range(4)]  # 120 % utilisation
    assert utilisation(messages) > 1
    lowest = analyse(messages, TAU)[-1]
    assert lowest.response_ns is None and not lowest.schedulable
