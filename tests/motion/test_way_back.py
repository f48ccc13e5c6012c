"""Frontier goals seen from where the robot stood before: the way out of a pocket."""

import math

import numpy as np

from reflex_gym.agents import ColourSequenceAgent, MapView, NearestFrontierAgent
from reflex_gym.mapping.frontiers import frontier_clusters
from reflex_gym.mapping.occupancy import FREE, OCCUPIED, UNKNOWN
from reflex_gym.mapping.reachability import Reachability
from reflex_gym.motion.way_back import goals_from_earlier_stops
from reflex_gym.robot import RobotParameters

RES = 0.05
PARAMS = RobotParameters()
ROOM = (-1.0, 0.0)  # a stop in the room, with room to turn
POCKET = (2.0, 0.0)  # the robot, at the end of the corridor


def _pocket_map() -> np.ndarray:
    """A 4 m x 4 m room (x -4..0, y -2..2) with an unseen opening in its west wall, and a
    0.7 m corridor east of it (to x = 3) whose mouth the map shows narrowed to 0.4 m (posts
    seen on arrival): the robot's centre cannot pass it on the map, driving straight or not."""
    n = 200
    cells = np.full((n, n), UNKNOWN, np.uint8)

    def box(x0, y0, x1, y1, value):
        (r0, c0), (r1, c1) = (_cell(x0, y0), _cell(x1, y1))
        cells[r0:r1, c0:c1] = value

    box(-4.05, -2.05, 0.05, 2.05, OCCUPIED)
    box(-4.0, -2.0, 0.0, 2.0, FREE)
    box(-4.05, -0.5, -4.0, 0.5, UNKNOWN)  # the opening: unseen beyond it
    box(0.0, -0.4, 3.05, 0.4, OCCUPIED)
    box(-0.05, -0.35, 3.0, 0.35, FREE)
    box(0.3, -0.35, 0.8, -0.2, OCCUPIED)  # the narrowed mouth
    box(0.3, 0.2, 0.8, 0.35, OCCUPIED)
    return cells


def _cell(x: float, y: float) -> tuple[int, int]:
    return int(round(y / RES)) + 100, int(round(x / RES)) + 100


def test_goals_are_seen_from_a_stop_the_robot_can_drive_back_to():
    cells = _pocket_map()
    view = MapView(cells, *POCKET, math.pi, RES)
    here = Reachability(cells, view.frame, POCKET, PARAMS, fill_specks=True)
    assert not here.connected[here.to_local(*ROOM)]  # the room is beyond the narrowing
    assert all(c.goal_xy is None for c in frontier_clusters(here, ground_distance=False))
    stops = list(goals_from_earlier_stops(cells, view.frame, [POCKET, ROOM], PARAMS, here=here))
    assert [s.xy for s in stops] == [ROOM]  # the pocket's own cells give nothing new
    goals = [c.goal_xy for c in stops[0].clusters if c.goal_xy is not None]
    assert goals and all(g[0] < -3.0 and abs(g[1]) < 1.0 for g in goals)  # at the opening
    assert all(stops[0].drivable(g) for g in goals)
    # a stop without room to turn is passed over
    assert list(goals_from_earlier_stops(cells, view.frame, [(1.5, 0.0)], PARAMS)) == []


def test_a_stop_a_cell_or_two_off_the_room_to_turn_stands_for_the_nearest_cell_with_room():
    # a target nudged to the edge of the cells with room to turn is reached a few cm off
    # them; that stop used to be passed over, the agents found no way out of the pocket and
    # stayed until the stall ended the episode (a SLAM office map turned by 17 degrees,
    # reference agent: 51 % searched, then 99.7 % with this)
    cells = _pocket_map()
    view = MapView(cells, *POCKET, math.pi, RES)
    here = Reachability(cells, view.frame, POCKET, PARAMS, fill_specks=True)
    off = (-0.40, 1.0)  # 0.40 m from the room's east wall: less than the 0.45 m to turn
    ly, lx = here.to_local(*off)
    assert not here.turnable[ly, lx]
    stops = list(goals_from_earlier_stops(cells, view.frame, [off], PARAMS, here=here))
    assert len(stops) == 1
    sy, sx = stops[0].reach.robot_cell
    assert stops[0].reach.turnable[sy, sx]
    assert math.dist(stops[0].xy, off) <= 0.10
    goals = [c.goal_xy for c in stops[0].clusters if c.goal_xy is not None]
    assert goals and all(g[0] < -3.0 for g in goals)
    assert all(stops[0].drivable(g) for g in goals)
    # farther than STOP_SNAP_M from any cell with room to turn: passed over
    assert list(goals_from_earlier_stops(cells, view.frame, [(-0.30, 1.0)], PARAMS)) == []


def _decide_in_the_room_then_in_the_pocket(agent) -> dict:
    cells = _pocket_map()
    before = cells.copy()  # the corridor's end not seen yet from the room
    before[_cell(0, -0.4)[0] : _cell(0, 0.4)[0], _cell(2.4, 0)[1] : _cell(3.1, 0)[1]] = UNKNOWN
    obs_room = {"map": before[None], "pose": np.array([*ROOM, 0.0], np.float32)}
    obs_pocket = {"map": cells[None], "pose": np.array([*POCKET, math.pi], np.float32)}
    agent.predict(obs_room, None, np.array([True]), True)
    action, _ = agent.predict(obs_pocket, None, np.array([False]), True)
    half = cells.shape[1] * RES / 2
    target = tuple(float(v) * half for v in np.asarray(action).reshape(-1)[:2])
    return {"target": target, **agent.last_explanations[0]}


def test_agents_in_a_pocket_choose_a_goal_seen_from_where_they_stood_before():
    # before: "no reachable frontier: stay" (frontier) or "no usable unsearched point: stay"
    # (reference), and the env ended the episode as if nothing were left
    # (gen-building-900012, reference agent: 36.1 %)
    for agent in (NearestFrontierAgent(), ColourSequenceAgent()):
        out = _decide_in_the_room_then_in_the_pocket(agent)
        assert out["how"].endswith("the way back first"), out["how"]
        assert out["target"][0] < -3.0, out
