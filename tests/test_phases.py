"""The per-phase breakdown (sim.phases): phases are exclusive and add up to the time they cover,
and spans overlap them (a run's frame records: tests/test_cli_run.py)."""
from fissure.sim.phases import SPANS, PhaseClock


class Ticks:
    """A clock that advances one second per reading."""

    def __init__(self):
        self.now = 0.0

    def __call__(self):
        self.now += 1.0
        return self.now


def test_a_phase_inside_another_pauses_it_and_the_phases_add_up_to_the_time_they_cover():
    clock = PhaseClock(timer=Ticks())
    before = clock.totals()  # reading 2
    clock.start("pcg")  # 3
    clock.start("pcg_coarse_solve")  # 4: pcg held 3..4
    clock.stop()  # 5: the solve held 4..5
    clock.stop()  # 6: pcg held 5..6
    with clock.span("redistribution_rounds"):  # 7 .. 10
        with clock.phase("assembly"):  # 8 .. 9
            pass
    after = clock.totals()  # 11
    seconds = PhaseClock.since(before, after)
    assert seconds == {"pcg": 2.0, "pcg_coarse_solve": 1.0, "assembly": 1.0, SPANS: {"redistribution_rounds": 3.0}}


def test_time_outside_every_phase_is_charged_to_none_and_empty_phases_are_left_out():
    clock = PhaseClock(timer=Ticks())
    before = clock.totals()
    clock.start("fracture")
    clock.stop()
    assert PhaseClock.since(before, clock.totals()) == {"fracture": 1.0}
    again = clock.totals()
    assert PhaseClock.since(again, clock.totals()) == {}
