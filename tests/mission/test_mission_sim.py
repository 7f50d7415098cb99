"""Whole fetches in home-1 through fetchctl, judged on the simulator's ground truth (slow: a minute or more each).

Each runs the whole daemon in-process on the lockstep clock
(:func:`fetchd.testing.mission_episode.run_mission`) and starts the mission
the way a person would, with ``fetchctl say`` / ``fetch`` / ``listen --wav``
on its socket. Success is the issue's: the mission ends DONE *and* the truth
— which the robot never reads — has the banana at its destination and out of
the gripper. The journal must hold every phase in order with its sim-time
duration. The crash test kills a ``fetchd run`` child with SIGKILL during
GRASP and restarts on the same state directory.

The fast checks of the judge itself (delivery on truth dicts) are at the top
and are not slow.
"""

from __future__ import annotations

import io
import json
import math
import shutil
import subprocess
import tempfile
import threading
from pathlib import Path

import pytest

from fetchd.cli.fetchctl import EXIT_OK, main
from fetchd.sim_driver.delivery import judge_delivery
from fetchd.testing.mission_episode import rpc_start, sim_overrides, went_past

from .test_mission_daemon import assert_interrupted_and_still, kill_during

BINS = [{"id": 0, "name": "banana bin"}]
FETCH_PHASES = ["LISTEN", "SEARCH", "PLAN_GRASP", "PRE_GRASP", "GRASP", "VERIFY_GRASP", "RETURN", "DELIVER", "DONE"]


# -- the judge, on truth dicts (fast) -----------------------------------------------------------
def _truth(objects, robot=(1.0, 2.0), held=None):
    return {"robot": {"x": robot[0], "y": robot[1], "theta": 0.0}, "held": held,
            "objects": [{"name": n, "class": c, "x": x, "y": y, "z": z} for n, c, x, y, z in objects],
            "bins": [{"name": "bin_tag0", "tag_id": 0, "x": 0.5, "y": 4.2, "tag_x": 0.65, "tag_y": 4.2}],
            "people": [{"name": "person_astronaut", "face": "astronaut", "x": 8.2, "y": 3.2}]}


BEFORE = _truth([("banana_1", "banana", 2.2, 3.6, 0.0), ("cup_1", "cup", 3.0, 2.5, 0.4)])
HOME = {"object": "banana", "destination": {"kind": "home"}}
BIN = {"object": "banana", "destination": {"kind": "tag", "id": 0, "name": "banana bin"}}
ASTRONAUT = {"object": "banana", "destination": {"kind": "person", "name": "astronaut"}}


@pytest.mark.parametrize("command, banana, held, delivered", [
    (HOME, (1.3, 2.2, 0.0), None, True),
    (HOME, (1.3, 2.2, 0.0), "banana_1", False),          # at home, but still in the hand
    (HOME, (1.3, 2.2, 0.3), None, False),                # not on the floor
    (HOME, (2.3, 2.2, 0.0), None, False),                # 1.3 m from home
    (HOME, (2.2, 3.6, 0.0), None, False),                # never moved
    (BIN, (0.55, 4.3, 0.02), None, True),
    (BIN, (0.5, 4.45, 0.02), None, False),               # 25 cm off along the bin's 40 cm side: outside
    (BIN, (0.56, 4.21, 0.35), None, False),              # on the rim, not in
    (ASTRONAUT, (7.4, 3.0, 0.0), None, True),
    (ASTRONAUT, (6.8, 3.0, 0.0), None, False),
])
def test_delivery_is_judged_on_truth(command, banana, held, delivered):
    after = _truth([("banana_1", "banana", *banana), ("cup_1", "cup", 3.0, 2.5, 0.4)], held=held)
    verdict = judge_delivery(command, BEFORE, after)
    assert verdict.delivered is delivered, verdict.verdict
    assert verdict.held is (held is not None)
    assert ("NOT" in verdict.verdict) is (not delivered)


def test_a_bin_footprint_follows_the_bin_yaw():
    rotated = {**_truth([("banana_1", "banana", 0.5, 4.45, 0.02)]), "bins": [
        {"name": "bin_tag0", "tag_id": 0, "x": 0.5, "y": 4.2, "tag_x": 0.5, "tag_y": 4.35}]}   # tag faces +y
    assert judge_delivery(BIN, BEFORE, rotated).delivered is False           # 0.25 m along its 0.30 m side
    rotated["objects"][0].update(x=0.6, y=4.3)
    assert judge_delivery(BIN, BEFORE, rotated).delivered is True


def test_a_destination_kind_the_judge_does_not_know_is_an_error():
    with pytest.raises(ValueError, match="expected home, tag or person"):
        judge_delivery({"object": "banana", "destination": {"kind": "garden"}}, BEFORE, BEFORE)


def test_per_phase_progress_counts_a_later_phase_only():
    phases = ["LISTEN", "SEARCH", "PLAN_GRASP", "PRE_GRASP", "GRASP", "PLAN_GRASP", "FAILED"]
    assert went_past(phases, "SEARCH") and went_past(phases, "PRE_GRASP")
    assert not went_past(phases, "GRASP") and not went_past(phases, "RETURN")
    assert went_past(FETCH_PHASES, "DELIVER")


# -- whole missions (slow) ---------------------------------------------------------------------
def fetchctl(*argv: str):
    """A mission start that runs ``fetchctl --json ARGV`` against the daemon's socket."""
    def start(sock: str) -> dict:
        out, err = io.StringIO(), io.StringIO()
        code = main(["--socket", sock, "--json", *argv], out=out, err=err)
        assert code == EXIT_OK, err.getvalue()
        return json.loads(out.getvalue())
    return start


def _overrides() -> dict:
    return sim_overrides("home-1", extra={"tags": {"destinations": BINS}})


def _check_delivered(ep, kind: str) -> None:
    print(f"\n{kind} delivery: {ep.result} ({ep.cause}) in {ep.sim_time:.1f} s of sim time, "
          f"{ep.wall_time:.1f} s of wall time; phases {' '.join(ep.phases)}")
    assert ep.result == "done", f"{ep.cause} in {ep.phase}: {ep.reason}"
    assert ep.delivery.kind == kind and ep.delivery.object == "banana_1"
    assert ep.delivery.delivered and not ep.delivery.held, ep.delivery.verdict
    # every phase of the fetch in order (a re-grasp or re-search may repeat some)
    it = iter(ep.phases)
    assert all(p in it for p in FETCH_PHASES), ep.phases
    assert all(ep.durations.get(p, 0.0) > 0.0 for p in FETCH_PHASES[1:-1]), ep.durations
    assert math.isclose(sum(ep.durations.values()), ep.sim_time, rel_tol=1e-6, abs_tol=1e-6)
    summary = json.loads(Path(ep.report, "summary.json").read_text())
    assert summary["outcome"] == "done" and summary["phases"] == ep.phases
    if kind == "person":       # where the search looked, for a reader of a failed hand-over
        assert summary["person_searches"][0]["target"] == "person:astronaut"


@pytest.mark.slow
@pytest.mark.timeout(1800)
def test_say_bring_me_the_banana_in_home_1_delivers_it_home():
    from fetchd.testing.mission_episode import run_mission
    ep = run_mission(fetchctl("say", "bring me the banana"), _overrides())
    assert ep.command == {"action": "fetch", "object": "banana", "destination": {"kind": "home"}}
    _check_delivered(ep, "home")


@pytest.mark.slow
@pytest.mark.timeout(1800)
def test_say_put_the_banana_in_the_banana_bin_drops_it_in_the_tag_bin():
    from fetchd.testing.mission_episode import run_mission
    ep = run_mission(fetchctl("say", "put the banana in the banana bin"), _overrides())
    assert ep.command["destination"] == {"kind": "tag", "id": 0, "name": "banana bin"}
    _check_delivered(ep, "tag")


@pytest.mark.slow
@pytest.mark.timeout(2400)
def test_say_take_the_banana_to_the_astronaut_hands_it_over():
    """The world's people are enrolled in the sim face set by default (astronaut, grace_hopper).
    The astronaut stands in the kitchen, two rooms from the banana, facing the door: the person
    search must look at the bodies it sees from face-recognition range, recognise her face,
    close in to hand-over distance, hold the object out and let go on the hand-over timeout."""
    from fetchd.testing.mission_episode import run_mission
    # the real camera's 640x480: at the 320x240 of the other tests a face is recognised only
    # from 1.3 to 2.0 m, at 640x480 out to 3 m, which a look-out at a body estimate that an
    # occluder moved needs (see fetchd.mission.person_search)
    over = sim_overrides("home-1", width=640, height=480, extra={"tags": {"destinations": BINS}})
    ep = run_mission(fetchctl("say", "take the banana to the astronaut"), over)
    assert ep.command["destination"] == {"kind": "person", "name": "astronaut"}
    _check_delivered(ep, "person")
    assert "released: nobody took it" in ep.reason, ep.reason       # the hand-over timeout let go


@pytest.mark.slow
@pytest.mark.timeout(2400)
def test_fetchctl_release_during_a_person_hand_over_lets_go_at_once():
    """As above, but the hand-over timeout is long (600 s) and ``fetchctl release`` comes as soon as
    the arm holds the banana out: the release is the user's, it ends ``placed`` within the
    DELIVER timeout, and the truth has the banana out of the gripper by the astronaut."""
    from fetchd.testing.mission_episode import run_mission
    over = sim_overrides("home-1", width=640, height=480, extra={
        "tags": {"destinations": BINS}, "mission": {"handover_release_timeout": 600.0}})
    posed = threading.Event()
    seen: dict = {}

    def on_any_event(sock: str, ev: dict) -> None:
        if ev.get("kind") != "manipulation" or "result" not in ev:
            return
        if ev.get("job") == "arm_pose" and ev.get("result") == "reached" and not posed.is_set():
            posed.set()
            threading.Thread(target=release, args=(sock,), daemon=True).start()
        elif ev.get("job") == "release":
            seen["release"] = ev

    def release(sock: str) -> None:      # off the publishing thread, which must not block
        out, err = io.StringIO(), io.StringIO()
        seen["code"] = main(["--socket", sock, "--json", "release", "--no-wait"], out=out, err=err)
        seen["err"] = err.getvalue()

    ep = run_mission(fetchctl("say", "take the banana to the astronaut"), over, on_any_event=on_any_event)
    _check_delivered(ep, "person")
    assert posed.is_set()
    assert seen.get("code") == EXIT_OK, seen
    assert "released: release requested" in ep.reason, ep.reason
    assert seen["release"]["result"] == "placed", seen["release"]
    assert ep.durations["DELIVER"] < over["mission"]["handover_release_timeout"] / 4, ep.durations


@pytest.mark.slow
@pytest.mark.timeout(1800)
def test_listen_to_an_espeak_recording_runs_the_same_job(tmp_path):
    if shutil.which("espeak-ng") is None:
        pytest.skip("espeak-ng is not installed")
    pytest.importorskip("pocketsphinx")
    from fetchd.testing.mission_episode import run_mission
    wav = tmp_path / "bring.wav"
    subprocess.run(["espeak-ng", "-v", "en-us", "-s", "150", "-w", str(wav), "bring me the banana"], check=True)
    # the socket method fetchctl listen calls, with room for the decoder's first build on a loaded
    # machine (fetchctl's own client gives up after 10 s)
    ep = run_mission(rpc_start("listen", {"wav": str(wav)}), _overrides())
    assert ep.transcript and "banana" in ep.transcript
    assert ep.command == {"action": "fetch", "object": "banana", "destination": {"kind": "home"}}
    _check_delivered(ep, "home")


@pytest.mark.slow
@pytest.mark.timeout(1800)
def test_kill_9_during_grasp_then_restart_shows_interrupted_and_the_arm_still():
    from fetchd import config as fconfig
    state = tempfile.mkdtemp(prefix="fdkg", dir="/tmp")
    try:
        over = _overrides()
        cfg = fconfig.load(None, over)
        config = Path(state, "sim.toml")
        config.write_text(fconfig.to_toml(cfg, with_docs=False))
        job = kill_during(["--driver", "sim", "--world", "home-1", "--state-dir", state], "GRASP",
                          ("command", {"text": "bring me the banana"}), config_path=str(config))
        assert_interrupted_and_still(state, job, "GRASP", {**over, "drivers": {"default": "sim"}})
    finally:
        shutil.rmtree(state, ignore_errors=True)
