"""The sharing seam (``minitaxis.sharing``): each rule on hand-made message sequences, the team
view's refusals (one counter each, never a raise, never a NaN near a Q-table), the learner's
own hooks, and the wire layout's size."""

import math

import pytest

from minitaxis import LearnerController, Params
from minitaxis.errors import BadParameter
from minitaxis.learner import Learner
from minitaxis import sharing
from minitaxis.sharing import TeamController, TeamMessage, TeamView

Q_A = (-1.0, -2.0, -0.5, 0.0, -4.0, -1.0, -0.25, -3.0)
Q_B = (-3.0, 0.0, -0.5, -2.0, -1.0, -1.0, -0.75, -1.0)


def msg(robot="robot_2", seq=0, best=10.0, q=None, stamp=0.0):
    return TeamMessage(robot, seq, best, q, stamp)


def test_a_valid_message_is_kept_and_the_team_best_is_the_largest():
    view = TeamView("robot_1", 5.0)
    assert view.receive(msg(best=12.0), 0.0)
    assert view.receive(msg("robot_3", best=30.0), 0.0)
    assert view.peers() == ["robot_2", "robot_3"]
    assert view.team_best(20.0) == 30.0 and view.team_best(40.0) == 40.0
    assert view.team_best(None) == 30.0 and TeamView("robot_1", 1.0).team_best(None) is None
    assert view.accepted == 2 and sum(view.rejected.values()) == 0


@pytest.mark.parametrize("bad,reason", [
    ({"robot": "robot_2"}, "type"),
    (msg(best=math.nan), "reading"),
    (msg(best=math.inf), "reading"),
    (msg(best="12"), "reading"),
    (msg(stamp=math.nan), "stamp"),
    (msg(q=Q_A + (0.0,)), "q-table"),  # a huge (here: one too many) Q-table
    (msg(q=tuple(range(10 ** 4))), "q-table"),
    (msg(q=Q_A[:7] + (math.nan,)), "q-table"),
    (msg(q=Q_A[:7] + (1e301,)), "q-table"),
    (msg(q="abcdefgh"), "q-table"),
    (msg(robot="2robot"), "robot"),
    (msg(robot="robot/2"), "robot"),
    (msg(robot=None), "robot"),
    (msg(seq=-1), "seq"),
    (msg(seq=1.5), "seq"),
    (msg(seq=True), "seq"),
    (msg(robot="robot_1"), "duplicate"),  # another robot with the receiver's own id
    (msg(robot="robot_9"), "unknown"),  # not one of the team listed
])
def test_a_bad_message_is_dropped_and_counted_by_its_reason(bad, reason):
    view = TeamView("robot_1", 5.0, team=("robot_1", "robot_2", "robot_3"))
    assert view.receive(msg(best=1.0, q=Q_B), 0.0)
    assert view.receive(bad, 1.0) is False  # never raises
    assert view.rejected[reason] == 1 and sum(view.rejected.values()) == 1
    assert view.notes and ("(%s)" % reason) in view.notes[0]
    assert view.team_best(0.0) == 1.0 and view.q_tables() == [Q_B]  # what it held, unchanged


def test_repeats_and_older_messages_are_dropped_a_restart_is_kept():
    view = TeamView("robot_1", 5.0)
    assert view.receive(msg(seq=3, best=5.0, stamp=10.0), 0.0)
    assert not view.receive(msg(seq=3, best=9.0, stamp=11.0), 0.1)  # the same seq again
    assert not view.receive(msg(seq=2, best=9.0, stamp=9.0), 0.2)  # older
    assert view.rejected["repeat"] == 2 and view.team_best(0.0) == 5.0
    assert view.receive(msg(seq=0, best=7.0, stamp=20.0), 0.3)  # restarted: seq 0, newer stamp
    assert view.latest("robot_2").best == 7.0


def test_silent_peers_leave_after_the_timeout():
    view = TeamView("robot_1", 2.0)
    view.receive(msg(best=50.0), 0.0)
    view.receive(msg("robot_3", best=20.0), 1.5)
    assert view.expire(2.0) == []
    assert view.expire(2.01) == ["robot_2"]
    assert view.team_best(1.0) == 20.0
    assert view.expire(10.0) == ["robot_3"] and view.team_best(1.0) == 1.0


def test_the_view_is_bounded():
    view = TeamView("robot_0", 5.0)
    for i in range(1, sharing.MAX_PEERS + 1):
        assert view.receive(msg("robot_%d" % i), 0.0)
    assert not view.receive(msg("robot_x"), 0.0) and view.rejected["full"] == 1
    assert view.receive(msg("robot_1", seq=1), 0.0)  # a known peer still updates


def test_q_average_and_q_best_on_hand_made_tables():
    own = [0.0, -1.0, -1.0, -1.0, -2.0, -2.0, -0.5, -0.5]
    assert sharing.q_average(own, [Q_A, Q_B]) == [
        (own[i] + Q_A[i] + Q_B[i]) / 3 for i in range(8)]
    assert sharing.q_average(own, [Q_A])[0] == -0.5
    assert sharing.q_best(own, [Q_A, Q_B]) == [0.0, 0.0, -0.5, 0.0, -1.0, -1.0, -0.25, -0.5]


def _learner(**params):
    rng = iter([0.5] * 3000).__next__
    return LearnerController(Learner(Params(**params), rng))


def test_best_reading_explores_below_the_teams_best_by_the_stay_explore_rule():
    c = _learner(epsilon=0.1, epsilon_explore=0.6, stay_fraction=0.8)
    view = TeamView("robot_1", 5.0)
    team = TeamController(c, sharing.BEST_READING, view)
    team.act(10.0)
    assert team.team_best == 10.0 and c.learner.epsilon_used == 0.1  # its own best: stays
    view.receive(msg(best=50.0), 0.0)
    team.act(11.0)  # 11 < 50 - 0.2 * 50 = 40: explore
    assert team.team_best == 50.0 and c.team_best == 50.0 and c.learner.epsilon_used == 0.6
    team.act(40.0)  # 40 >= 40: stay
    assert c.learner.epsilon_used == 0.1
    team.act(39.9)
    assert c.learner.epsilon_used == 0.6
    assert team.message(3.0) == TeamMessage("robot_1", 0, 40.0, None, 3.0)  # its own best


def test_best_reading_alone_is_stay_explore_with_its_own_best():
    """No peer: the team's best is the robot's own, so the rule is the stay-explore variant's."""
    plain = _learner(epsilon_schedule="stay-explore", epsilon_explore=0.6, stay_fraction=0.8)
    team = TeamController(_learner(epsilon_explore=0.6, stay_fraction=0.8),
                          sharing.BEST_READING, TeamView("robot_1", 5.0))
    for x in (10.0, 30.0, 20.0, 25.0, 31.0, 5.0, 24.0):
        plain.act(x)
        team.act(x)
        assert team.controller.learner.epsilon_used == plain.learner.epsilon_used
        assert (team.phase, team.state, team.action) == (plain.phase, plain.state, plain.action)


@pytest.mark.parametrize("mode,rule", [(sharing.Q_AVERAGE, sharing.q_average),
                                       (sharing.Q_BEST, sharing.q_best)])
def test_q_modes_merge_every_k_decisions_with_the_peers_latest_tables(mode, rule):
    c = _learner()
    view = TeamView("robot_1", 100.0)
    team = TeamController(c, mode, view, merge_every=3)
    view.receive(msg(q=Q_A), 0.0)
    view.receive(msg("robot_3", q=Q_B), 0.0)
    for x in (3.0, 2.0):  # falling readings: penalties, a Q-table of its own
        team.act(x)
    before = c.q_values()
    assert team.merges == 0
    alone = _learner()
    for x in (3.0, 2.0, 1.0):
        alone.act(x)
    team.act(1.0)  # the third decision: its own update, then the merge
    assert team.merges == 1
    assert c.q_values() == rule(alone.q_values(), [Q_A, Q_B])
    assert before != c.q_values()
    m = team.message(1.0)
    assert m.q == tuple(c.q_values()) and m.seq == 0 and team.message(2.0).seq == 1


def test_no_peer_table_no_merge_and_no_mode_no_message():
    c = _learner()
    team = TeamController(c, sharing.Q_BEST, TeamView("robot_1", 1.0), merge_every=1)
    team.act(1.0)
    assert team.merges == 0
    none = TeamController(_learner(), sharing.NONE, TeamView("robot_1", 1.0))
    none.act(1.0)
    assert not none.due(0.0)


def test_messages_are_due_every_period():
    team = TeamController(_learner(), sharing.BEST_READING, TeamView("robot_1", 1.0),
                          period_s=1.0)
    assert not team.due(0.0)  # nothing sensed yet
    team.act(1.0)
    assert team.due(0.0)
    team.message(0.0)
    assert not team.due(0.5) and team.due(1.0)


def test_a_controller_without_the_hooks_is_refused():
    from minitaxis.baselines.run_tumble import RunAndTumble

    with pytest.raises(BadParameter, match="needs a controller with q_values, load_q"):
        TeamController(RunAndTumble(), sharing.Q_AVERAGE, TeamView("robot_1", 1.0))
    with pytest.raises(BadParameter, match="share='gossip' is invalid"):
        TeamController(RunAndTumble(), "gossip", TeamView("robot_1", 1.0))
    with pytest.raises(BadParameter, match="robot id 'robot 1' is invalid"):
        TeamView("robot 1", 1.0)


def test_the_learners_hooks_refuse_bad_values_and_change_nothing():
    c = _learner()
    c.act(1.0)
    c.act(0.5)
    q = c.q_values()
    for bad in ([0.0] * 7, [math.nan] + [0.0] * 7, [1e301] * 8, "12345678", None):
        with pytest.raises(BadParameter):
            c.load_q(bad)
        assert c.q_values() == q
    with pytest.raises(ValueError):
        c.team_best = math.nan
    assert c.team_best is None
    c.team_best = 3
    assert c.team_best == 3.0


def test_a_thesis_learner_without_a_team_has_no_variants():
    """The team hook costs nothing alone: at the defaults the learner is the rule alone."""
    c = _learner()
    assert c.learner.variants is None and c.team_best is None
    c.team_best = None
    assert c.learner.variants is None
