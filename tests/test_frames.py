"""Frame (tool) limits: coefficients against finite differences of Pinocchio's frame
placement, retimed motions against finite differences of the frame's positions at 20001
instants, toppra's generic constraints, and the errors of bad input."""

import numpy as np
import pinocchio as pin
import pytest

import jointtime
from jointtime import InvalidInputError, Limits
from jointtime.frames import FrameAcceleration, FrameAxisAcceleration, FrameLimit, FrameSpeed
from jointtime.kinematics import JointCoordinates

from conftest import TOL, motion_ratios

PANDA = jointtime.load_robot("panda")
UR5 = jointtime.load_robot("ur5")
TOOL = {"panda": "panda_hand", "ur5": "tool0"}


def _placements(model, frame, Q):
    """Positions (N, 3) and rotations (N, 3, 3) of ``frame`` at joint coordinates ``Q`` (N, nv):
    Pinocchio's zeroth-order forward kinematics, nothing of jointtime's but the angle map."""
    data, fid, to_q = model.createData(), model.getFrameId(frame), JointCoordinates(model)
    p, R = np.empty((len(Q), 3)), np.empty((len(Q), 3, 3))
    for i, q in enumerate(to_q(Q)):
        pin.forwardKinematics(model, data, q)
        M = pin.updateFramePlacement(model, data, fid)
        p[i], R[i] = M.translation, M.rotation
    return p, R


def tool_motion(traj, model, frame, samples=TOL["samples"]):
    """Worst translational speed [m/s], rotational speed [rad/s] and acceleration norm [m/s^2]
    of ``frame`` along ``traj``: finite differences of its placements at ``samples`` instants."""
    t = np.linspace(0.0, traj.duration, samples)
    dt = t[1] - t[0]
    p, R = _placements(model, frame, traj(t))
    speed = np.linalg.norm(np.diff(p, axis=0), axis=1) / dt
    turn = np.array([np.linalg.norm(pin.log3(R[i].T @ R[i + 1])) for i in range(len(R) - 1)]) / dt
    acc = np.linalg.norm(p[2:] - 2.0 * p[1:-1] + p[:-2], axis=1) / dt**2
    axes = np.abs(p[2:] - 2.0 * p[1:-1] + p[:-2]).max(axis=0) / dt**2
    return speed.max(), turn.max(), acc.max(), axes


def _path(robot, seed, n=(3, 6)):
    rng = np.random.default_rng(seed)
    return jointtime.JointPath.from_waypoints(robot.random_waypoints(int(rng.integers(*n)), rng))


def _limits(robot, **frame):
    name = TOOL[robot.name]
    return Limits(robot.limits.velocity, robot.limits.acceleration, position=robot.limits.position,
                  model=robot.model, frames=[FrameLimit(name, **frame)])


def _continuous_arm():
    """Three joints, the first continuous (``nq = 4 > nv = 3``), with a tool frame."""
    model = pin.Model()
    inertia = pin.Inertia.FromBox(1.0, 0.1, 0.1, 0.4)
    parent = 0
    for i, joint in enumerate((pin.JointModelRUBZ(), pin.JointModelRY(), pin.JointModelRY())):
        place = pin.SE3(np.eye(3), np.array([0.0, 0.0, 0.3 if i else 0.1]))
        parent = model.addJoint(parent, joint, place, f"j{i}")
        model.appendBodyToJoint(parent, inertia, pin.SE3(np.eye(3), np.array([0.0, 0.0, 0.2])))
    model.addFrame(pin.Frame("tool", parent, 0, pin.SE3(np.eye(3), np.array([0.05, 0.0, 0.35])),
                             pin.FrameType.OP_FRAME))
    return model


# ---------------------------------------------------------------- coefficients

@pytest.mark.parametrize("robot, frame", [(PANDA, "panda_hand"), (UR5, "tool0"), (None, "tool")])
def test_coefficients_match_finite_differences_of_the_placement(robot, frame):
    """``J q'`` and ``J q'' + (dJ/du) q'`` are the first and second ``u``-derivatives of the frame's
    position; ``|J_w q'|`` the rate of its rotation angle (continuous joints included)."""
    if robot is None:
        model = _continuous_arm()
        W = np.array([[0.0, 0.3, -0.4], [2.5, -0.2, 0.6], [5.0, 0.5, 0.1], [7.0, -0.4, -0.3]])
        path = jointtime.JointPath.from_waypoints(W)
    else:
        model, path = robot.model, _path(robot, 3)
    u = np.linspace(*path.interval, 41)[1:-1]
    h = 1e-4 * path.length
    speed = FrameSpeed(model, frame, 1.0).coefficients(path, u)
    turn = FrameSpeed(model, frame, 1.0, angular=True).coefficients(path, u)
    axes = FrameAxisAcceleration(model, frame, 1.0).coefficients(path, u)
    local = FrameAxisAcceleration(model, frame, 1.0, axes="local").coefficients(path, u)
    # central differences: first derivatives with a step of 1e-5 path lengths, second with 1e-4
    # (truncation ~1e-8 either way, rounding ~1e-11 and ~1e-9)
    (pm, Rm), (pp, Rp) = (_placements(model, frame, path(u + s)) for s in (-0.1 * h, 0.1 * h))
    dp = (pp - pm) / (0.2 * h)
    (qm, _), (q0, R0), (qp, _) = (_placements(model, frame, path(u + s)) for s in (-h, 0.0, h))
    ddp = (qp - 2 * q0 + qm) / h**2
    scale, scale2 = np.abs(dp).max(), np.abs(ddp).max()
    np.testing.assert_allclose(axes.a, dp, atol=1e-7 * scale)
    np.testing.assert_allclose(axes.b, ddp, atol=1e-5 * scale2)
    np.testing.assert_allclose(speed.a[:, 0], np.linalg.norm(dp, axis=1), atol=1e-7 * scale)
    rate = np.array([np.linalg.norm(pin.log3(a.T @ b)) for a, b in zip(Rm, Rp)]) / (0.2 * h)
    np.testing.assert_allclose(turn.a[:, 0], rate, atol=1e-7 * rate.max())
    np.testing.assert_allclose(local.a, np.einsum("pji,pj->pi", R0, dp), atol=1e-7 * scale)
    np.testing.assert_allclose(local.b, np.einsum("pji,pj->pi", R0, ddp), atol=1e-5 * scale2)


def test_polygon_is_inside_the_disc_and_contains_its_inradius():
    """For any ``(udot, uddot)``, the polygon's worst component lies between ``cos(pi / 2m)`` and 1
    of the acceleration's norm (from finite differences: ``p'' udot^2 + p' uddot``)."""
    path = _path(PANDA, 5)
    u = np.linspace(*path.interval, 30)[1:-1]
    lim = FrameAcceleration(PANDA.model, "panda_hand", 2.0)
    cf = lim.coefficients(path, u)
    h = 1e-4 * path.length
    pm, p0, pp = (_placements(PANDA.model, "panda_hand", path(u + s))[0] for s in (-h, 0.0, h))
    dp, ddp = (pp - pm) / (2 * h), (pp - 2 * p0 + pm) / h**2
    rng = np.random.default_rng(0)
    for _ in range(20):
        sd, sdd = rng.uniform(0, 2, len(u)), rng.normal(0, 3, len(u))
        norm = np.linalg.norm(ddp * sd[:, None] ** 2 + dp * sdd[:, None], axis=1)
        worst = np.abs(cf.a * sdd[:, None] + cf.b * (sd**2)[:, None]).max(axis=1)
        assert np.all(worst <= norm * (1 + 1e-5) + 1e-9)
        assert np.all(worst >= lim.shrink * norm * (1 - 1e-5) - 1e-9)
    assert np.all(cf.hi == 2.0 * lim.shrink)


# ---------------------------------------------------------------- retimed motions

@pytest.mark.parametrize("robot, seed", [(PANDA, 0), (UR5, 1)], ids=lambda x: getattr(x, "name", x))
def test_coarse_polygon_keeps_the_norm_below_the_limit(robot, seed):
    """With a square (``pairs=2``, inradius ``cos(pi/4)`` of the disc) the polygon's sides sit at
    ``0.707 A``: the tool's acceleration norm from finite differences of its positions stays
    <= ``A`` and reaches past the inradius.  The circumscribed square (sides at ``A``) would let
    the norm reach ``1.41 A`` where the acceleration points at a corner."""
    frame, amax = TOOL[robot.name], 0.5
    square = FrameAcceleration(robot.model, frame, amax, pairs=2)
    traj = jointtime.retime(_path(robot, seed), list(robot.limits.constraints) + [square])
    _, _, a, _ = tool_motion(traj, robot.model, frame)
    assert square.shrink * amax * 0.999 <= a <= amax * (1 + TOL["limit"]), a / amax


def _check_motion(traj, robot, frame, speed=None, acceleration=None, angular=None, axes=None):
    v, w, a, per_axis = tool_motion(traj, robot.model, frame)
    for got, bound in ((v, speed), (w, angular), (a, acceleration)):
        if bound is not None:
            assert got <= bound * (1 + TOL["limit"]), (got, bound)
    if axes is not None:
        assert np.all(per_axis <= axes * (1 + TOL["limit"])), (per_axis, axes)
    rv, ra = motion_ratios(traj, robot.limits.velocity, robot.limits.acceleration)
    assert rv <= 1 + TOL["limit"] and ra <= 1 + TOL["limit"]
    return v, w, a


def speed_cases(seeds):
    return [(robot, seed, vmax) for robot in (PANDA, UR5) for vmax in (0.25, 1.0) for seed in seeds]


def _speed_case(robot, seed, vmax):
    path = _path(robot, seed)
    traj = jointtime.retime(path, _limits(robot, speed=vmax))
    v, _, _ = _check_motion(traj, robot, TOOL[robot.name], speed=vmax)
    if v < 0.98 * vmax:  # not binding: then the joint limits alone keep the tool below it
        free = jointtime.retime(path, robot.limits)
        assert tool_motion(free, robot.model, TOOL[robot.name])[0] <= vmax * (1 + TOL["limit"])
        assert traj.duration == pytest.approx(free.duration, rel=1e-3)
    return traj


@pytest.mark.parametrize("robot, seed, vmax", speed_cases(range(2)), ids=lambda x: getattr(x, "name", x))
def test_tool_speed_holds_between_instants(robot, seed, vmax):
    _speed_case(robot, seed, vmax)


@pytest.mark.stress
@pytest.mark.parametrize("robot, seed, vmax", speed_cases(range(100, 113)), ids=lambda x: getattr(x, "name", x))
def test_tool_speed_holds_between_instants_many(robot, seed, vmax):
    _speed_case(robot, seed, vmax)


def _acceleration_case(robot, seed, amax, axes=False):
    path = _path(robot, seed)
    frame = TOOL[robot.name]
    limits = _limits(robot, axis_acceleration=amax) if axes else _limits(robot, acceleration=amax)
    traj = jointtime.retime(path, limits)
    _, _, a = _check_motion(traj, robot, frame, acceleration=None if axes else amax,
                            axes=np.full(3, amax) if axes else None)
    if not axes:
        # binding: within the polygon's shrink of the bound somewhere
        assert a >= 0.97 * amax * FrameAcceleration(robot.model, frame, amax).shrink
    return traj


@pytest.mark.parametrize("robot, seed", [(PANDA, 0), (UR5, 1)], ids=lambda x: getattr(x, "name", x))
def test_tool_acceleration_norm_holds_between_instants(robot, seed):
    _acceleration_case(robot, seed, 0.5)


def test_tool_axis_acceleration_and_angular_speed_hold():
    path = _path(PANDA, 7)
    limits = _limits(PANDA, axis_acceleration=0.4, angular_speed=0.5)
    traj = jointtime.retime(path, limits)
    _, w, _ = _check_motion(traj, PANDA, "panda_hand", angular=0.5, axes=np.full(3, 0.4))
    ratios = traj.info.details["check"]
    assert max(ratios["panda_hand angular speed"], ratios["panda_hand axis acceleration"]) > 0.999


@pytest.mark.stress
@pytest.mark.parametrize("robot, seed", [(r, s) for r in (PANDA, UR5) for s in range(200, 211)],
                         ids=lambda x: getattr(x, "name", x))
def test_tool_acceleration_holds_between_instants_many(robot, seed):
    _acceleration_case(robot, seed, 0.5)


def test_continuous_joint_arm_tool_speed():
    model = _continuous_arm()
    W = np.array([[0.0, 0.3, -0.4], [2.5, -0.2, 0.6], [5.0, 0.5, 0.1], [7.0, -0.4, -0.3]])
    path = jointtime.JointPath.from_waypoints(W)
    limits = Limits(np.full(3, 2.0), np.full(3, 4.0), model=model, frames=[FrameLimit("tool", speed=0.3)])
    traj = jointtime.retime(path, limits)
    t = np.linspace(0, traj.duration, TOL["samples"])
    p, _ = _placements(model, "tool", traj(t))
    v = np.linalg.norm(np.diff(p, axis=0), axis=1).max() / (t[1] - t[0])
    assert 0.98 * 0.3 <= v <= 0.3 * (1 + TOL["limit"])


def test_frame_limit_costs_time_and_is_reported():
    path = _path(PANDA, 11)
    free = jointtime.retime(path, PANDA.limits)
    slow = jointtime.retime(path, _limits(PANDA, speed=0.25))
    assert slow.duration > 1.05 * free.duration
    assert slow.info.details["check"]["panda_hand speed"] == pytest.approx(1.0, abs=TOL["limit"])


# ---------------------------------------------------------------- toppra

def test_toppra_holds_the_frame_limits_at_its_grid_points():
    """TOPP-RA through toppra's generic constraints: the tool speed from Pinocchio's frame Jacobian
    at its grid points is within the limit, and it binds."""
    path = _path(PANDA, 2)
    traj = jointtime.retime(path, _limits(PANDA, speed=0.25, acceleration=0.8), method="toppra",
                            grid_points=400)
    model, data = PANDA.model, PANDA.model.createData()
    fid = model.getFrameId("panda_hand")
    grid = np.linspace(*path.interval, 400)
    np.testing.assert_allclose(traj.law.u, grid)
    sd = traj.law.sd
    speeds = []
    for q, d1, s in zip(path(grid), path(grid, 1), sd):
        J = pin.computeFrameJacobian(model, data, q, fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        speeds.append(np.linalg.norm(J[:3] @ d1) * s)
    assert max(speeds) <= 0.25 * (1 + 1e-6)
    assert max(speeds) >= 0.99 * 0.25


# ---------------------------------------------------------------- errors

@pytest.mark.parametrize("build, match", [
    (lambda: Limits(PANDA.limits.velocity, PANDA.limits.acceleration, model=PANDA.model,
                    frames=[FrameLimit("gripper_tip", speed=0.2)]),
     "frame 'gripper_tip' is not a frame of the model"),
    (lambda: FrameLimit("panda_hand", speed=-0.25), r"frame 'panda_hand': speed limit -0.25 must be positive"),
    (lambda: FrameLimit("panda_hand", acceleration=float("nan")), r"frame 'panda_hand': acceleration limit nan"),
    (lambda: FrameLimit("panda_hand", axis_acceleration=[1.0, 2.0]), "axis acceleration limits must be one"),
    (lambda: FrameLimit("panda_hand"), r"FrameLimit\('panda_hand'\) has no bound"),
    (lambda: Limits(PANDA.limits.velocity, PANDA.limits.acceleration,
                    frames=[FrameLimit("panda_hand", speed=0.25)]),
     r"frame limits \('panda_hand'\) need the arm's model"),
    (lambda: Limits(PANDA.limits.velocity, PANDA.limits.acceleration, model=PANDA.model,
                    frames=["panda_hand"]), r"frames\[0\] must be a FrameLimit"),
    (lambda: Limits(UR5.limits.velocity, UR5.limits.acceleration, model=PANDA.model,
                    frames=[FrameLimit("panda_hand", speed=0.25)]), "model has nv = 7"),
    (lambda: FrameSpeed(PANDA.model, "hand", 0.3), "frame 'hand' is not a frame"),
])
def test_bad_frame_input(build, match):
    with pytest.raises(InvalidInputError, match=match):
        build()


# ---------------------------------------------------------------- command line

def test_command_line_tool_speed(tmp_path, capsys):
    """``jointtime retime --tool-frame panda_hand --tool-speed 0.25``: the written samples' tool
    speed (chords of Pinocchio's frame positions, 1 ms apart) holds the bound and reaches it."""
    from jointtime import io
    from jointtime.cli import main

    f, out = tmp_path / "w.npy", tmp_path / "t.npz"
    np.save(f, PANDA.random_waypoints(4, np.random.default_rng(1)))
    assert main(["retime", str(f), "--robot", "panda", "--tool-frame", "panda_hand", "--tool-speed", "0.25",
                 "-o", str(out)]) == 0
    assert "panda_hand speed ratio" in capsys.readouterr().err
    s = io.read_trajectory(out)
    p, _ = _placements(PANDA.model, "panda_hand", s.q)
    v = np.linalg.norm(np.diff(p, axis=0), axis=1) / np.diff(s.t)
    assert 0.99 * 0.25 <= v.max() <= 0.25 * (1 + TOL["limit"])


@pytest.mark.parametrize("extra, expect", [
    (["--tool-frame", "gripper", "--tool-speed", "0.2"], "frame 'gripper' is not a frame of the model"),
    (["--tool-speed", "0.2"], "--tool-speed given without --tool-frame"),
    (["--tool-frame", "panda_hand"], "give --tool-speed and/or --tool-acceleration"),
    (["--tool-frame", "panda_hand", "--tool-acceleration", "-1"], "acceleration limit -1.0 must be positive"),
])
def test_command_line_bad_tool_options(tmp_path, capsys, extra, expect):
    from jointtime.cli import main

    f = tmp_path / "w.npy"
    np.save(f, PANDA.random_waypoints(3, np.random.default_rng(1)))
    assert main(["retime", str(f), "--robot", "panda", *extra]) == 2
    err = capsys.readouterr().err
    assert expect in err and "Traceback" not in err


# ---------------------------------------------------------------- Pilz

PILZ = """cartesian_limits:
  max_trans_vel: 1
  max_trans_acc: 2.25
  max_trans_dec: -5
  max_rot_vel: 1.57
"""


def test_pilz_cartesian_limits(tmp_path):
    f = tmp_path / "cartesian_limits.yaml"
    f.write_text(PILZ)
    for source in (f, str(f), PILZ):
        lim = FrameLimit.from_pilz(source, "panda_hand")
        assert (lim.speed, lim.angular_speed, lim.acceleration) == (1.0, 1.57, 2.25)
    assert FrameLimit.from_pilz(PILZ.replace("-5", "-1.5"), "panda_hand").acceleration == 1.5
    with pytest.raises(InvalidInputError, match="max_trans_vel -1.0 must be positive"):
        FrameLimit.from_pilz(PILZ.replace("max_trans_vel: 1", "max_trans_vel: -1"), "tool0")
    with pytest.raises(InvalidInputError, match="cannot read Pilz cartesian limits"):
        FrameLimit.from_pilz(str(tmp_path / "missing.yaml"), "tool0")
    with pytest.raises(InvalidInputError, match="expected a 'cartesian_limits' mapping"):
        FrameLimit.from_pilz("joint_limits:\n  a: 1\n", "tool0")


def test_cartesian_table_libfranka_layout():
    """A table in the layout of libfranka's rate_limiting.h constants: the three bounds
    FrameLimit holds are taken, the others are not; a misspelt key or a nonpositive bound is
    refused by name."""
    table = {"max_trans_vel": 1.7, "max_trans_acc": 13.0, "max_trans_jerk": 6500.0,
             "max_rot_vel": 2.5, "max_rot_acc": 25.0, "max_rot_jerk": 12500.0}
    lim = FrameLimit.from_cartesian(table, "panda_hand_tcp")
    assert (lim.frame, lim.speed, lim.angular_speed, lim.acceleration) == ("panda_hand_tcp", 1.7, 2.5, 13.0)
    assert lim.axis_acceleration is None
    with pytest.raises(InvalidInputError, match="unknown key\\(s\\) 'max_trans_velocity'"):
        FrameLimit.from_cartesian({"max_trans_velocity": 1.0}, "panda_hand")
    with pytest.raises(InvalidInputError, match="max_rot_acc 0.0 must be positive"):
        FrameLimit.from_cartesian({**table, "max_rot_acc": 0}, "panda_hand")
    with pytest.raises(InvalidInputError, match="none of max_trans_vel"):
        FrameLimit.from_cartesian({"max_rot_jerk": 1.0}, "panda_hand")
    with pytest.raises(InvalidInputError, match="max_trans_vel must be a number"):
        FrameLimit.from_cartesian({"max_trans_vel": "fast"}, "panda_hand")


def test_a_moving_start_beyond_the_tool_speed_names_the_frame():
    # the start speed's tool speed, |J_v q'(0)| udot0, computed here with Pinocchio's own
    # frame Jacobian: the error must name the frame and that value, not a joint
    rb = PANDA
    q0 = np.array([0.0, -0.5, 0.0, -2.0, 0.0, 1.5, 0.7])
    path = jointtime.JointPath.from_waypoints([q0, q0 + 0.3])
    lim = Limits(rb.limits.velocity, rb.limits.acceleration, model=rb.model,
                 frames=[FrameLimit("panda_hand", speed=0.05)])
    data = rb.model.createData()
    fid = rb.model.getFrameId("panda_hand")
    J = pin.computeFrameJacobian(rb.model, data, q0, fid, pin.LOCAL_WORLD_ALIGNED)[:3]
    speed = float(np.linalg.norm(J @ np.ravel(path(np.array([0.0]), 1))))
    with pytest.raises(jointtime.InfeasibleError) as err:
        jointtime.retime(path, lim, start_velocity=1.0)
    msg = str(err.value)
    assert "frame 'panda_hand' speed" in msg and "joint" not in msg, msg
    assert float(msg.split("speed ")[1].split()[0]) == pytest.approx(speed, rel=1e-5), (speed, msg)


@pytest.mark.parametrize("axis", [0, 2])
def test_a_start_beyond_an_axis_acceleration_names_the_axis(axis):
    # the start's tool acceleration by Pinocchio (classical acceleration of the frame's
    # origin, world axes) at qd = q' udot0, qdd = q' uddot0 + q'' udot0^2 (eq. 2)
    rb = PANDA
    q0 = np.array([0.0, -0.5, 0.0, -2.0, 0.0, 1.5, 0.7])
    path = jointtime.JointPath.from_waypoints([q0, q0 + 0.3])
    bound = np.full(3, 10.0)
    bound[axis] = 1e-3
    lim = Limits(rb.limits.velocity, rb.limits.acceleration, model=rb.model,
                 frames=[FrameLimit("panda_hand", axis_acceleration=bound)])
    sd, sdd = 0.2, 0.5
    d1, d2 = (np.ravel(path(np.array([0.0]), k)) for k in (1, 2))
    data = rb.model.createData()
    pin.forwardKinematics(rb.model, data, q0, d1 * sd, d1 * sdd + d2 * sd**2)
    acc = pin.getFrameClassicalAcceleration(rb.model, data, rb.model.getFrameId("panda_hand"),
                                            pin.LOCAL_WORLD_ALIGNED).linear
    with pytest.raises(jointtime.InfeasibleError) as err:
        jointtime.retime(path, lim, start_velocity=sd, start_acceleration=sdd)
    msg = str(err.value)
    assert f"frame 'panda_hand' acceleration along world {'xyz'[axis]}" in msg, msg
    value = float(msg.split(f"world {'xyz'[axis]} ")[1].split()[0])
    assert value == pytest.approx(acc[axis], rel=1e-5), (acc, msg)
