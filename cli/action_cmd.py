"""``rgw action``: send a goal, show its progress, say truthfully how it ended.

The outcome is the goal's status *and* the result's own verdict: a result with
``success: false`` (``result: false`` for AutoCharging) is a failure whatever the status
says. Progress is shown on one scale, 0-100 %, whatever the action's feedback uses: a
rich progress bar on a terminal, plain lines in a pipe, JSON lines with ``--jsonl``.
"""

from __future__ import annotations

import argparse
import json
import queue
import signal
import sys
import threading
import time
from typing import Any, Final

from schemas import ACTIONS, STATUS_CANCELED, STATUS_NAMES, STATUS_SUCCEEDED

from . import names
from .client_cmds import check, error_code
from .common import Subparsers, client_options, command, connect, timeout_of
from .exitcodes import CANCELED, FAILED, OK, REJECTED, TIMEOUT, CliError
from .inputs import message
from .output import builtins, is_terminal

EXAMPLES = """
rgw action /supervisor/change_system_mode '{target_mode: MAPPING}'
rgw action /control/move_robot '{type: MoveJoint, motion_group: Torso, target: [0, 0.2, -0.2]}'
rgw action /control/move_robot "$(rgw schema --proto /control/move_robot)"   # edit first
(progress as it comes; Ctrl-C cancels the goal; exit status 0 only if it succeeded)
"""
#: Actions whose feedback ``progress`` is a fraction (0-1): shown times 100.
FRACTION_PROGRESS: Final = frozenset({"robot_interfaces/action/MoveRobot"})


def register(sub: Subparsers) -> None:
    a = command(sub, "action", "send an action goal, show progress and the outcome", EXAMPLES)
    a.add_argument("name")
    a.add_argument("goal", nargs="?", default="{}", help="the goal, YAML flow syntax or JSON")
    a.add_argument(
        "--jsonl",
        action="store_true",
        help="one JSON object per event (accepted, feedback, result)",
    )
    client_options(
        a,
        "seconds to wait for the gateway and the goal's acceptance (default 10); given, "
        "also the most the goal may run: then it is canceled and rgw exits 7",
    )
    a.set_defaults(func=cmd_action)


def percent(action_type: str, fb: Any) -> float | None:
    p = getattr(fb, "progress", None)
    if not isinstance(p, (int, float)):
        return None
    return float(p) * (100.0 if action_type in FRACTION_PROGRESS else 1.0)


def fb_text(fb: Any) -> str:
    for f in ("status", "state"):
        v = getattr(fb, f, None)
        if isinstance(v, str) and v:
            return v
    return ""


def verdict(result: Any) -> tuple[bool | None, str]:
    """The result's own success flag (None when it has none) and its message."""
    ok = getattr(result, "success", None)
    if not isinstance(ok, bool):
        ok = getattr(result, "result", None)
    msg = getattr(result, "message", "")
    return (ok if isinstance(ok, bool) else None), (msg if isinstance(msg, str) else "")


class View:
    """Where the events go: a rich bar, plain lines or JSON lines."""

    def __init__(self, action_type: str, jsonl: bool) -> None:
        self.type = action_type
        self.jsonl = jsonl
        self.rich = not jsonl and is_terminal()
        self.progress: Any = None
        self.task: Any = None
        self.canceling = False

    def accepted(self, goal_id: str) -> None:
        if self.jsonl:
            self._json({"event": "accepted", "goal_id": goal_id})
            return
        print(f"goal accepted: {goal_id}", flush=True)
        if self.rich:
            from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

            self.progress = Progress(
                TextColumn("{task.description}"),
                BarColumn(),
                TextColumn("{task.percentage:>5.1f} %"),
                TimeElapsedColumn(),
            )
            self.progress.start()
            self.task = self.progress.add_task("waiting", total=100.0)

    def feedback(self, fb: Any) -> None:
        pct = percent(self.type, fb)
        text = fb_text(fb)
        if self.canceling and text == "failed":
            text = "canceling"
        if self.jsonl:
            self._json({"event": "feedback", "progress": pct, "text": text,
                        "feedback": builtins(fb)})  # fmt: skip
        elif self.progress is not None:
            kw: dict[str, Any] = {"description": text or "running"}
            if pct is not None:
                kw["completed"] = pct
            self.progress.update(self.task, **kw)
        else:
            shown = f"{pct:5.1f} % " if pct is not None else ""
            print(f"feedback: {shown}{text}  {json.dumps(builtins(fb))}", flush=True)

    def note(self, text: str) -> None:
        if self.progress is not None:
            self.progress.console.print(text)
        else:
            print(text, file=sys.stderr, flush=True)

    def close(self) -> None:
        """Stop the bar (and give the terminal its cursor back); safe to call twice."""
        if self.progress is not None:
            self.progress.stop()
            self.progress = None

    def finished(self, line: str, res: Any) -> None:
        self.close()
        if self.jsonl:
            self._json({"event": "result", "outcome": line.split(":")[0],
                        "status": STATUS_NAMES.get(res.status, str(res.status)),
                        "result": builtins(res.result)})  # fmt: skip
            return
        print(f"status: {line}")
        print(f"result: {json.dumps(builtins(res.result))}", flush=True)

    def _json(self, obj: Any) -> None:
        sys.stdout.write(json.dumps(obj, separators=(",", ":")) + "\n")
        sys.stdout.flush()


def cmd_action(args: argparse.Namespace) -> int:
    from gateway.client import GoalRejected, ServiceError

    e = names.endpoint(args.name, ("act",))
    act = ACTIONS[e.type]
    goal = check(message(args.goal, act.Goal), act.Goal)
    view = View(e.type, args.jsonl)
    inbox: queue.Queue[tuple[str, Any]] = queue.Queue()
    with connect(args) as robot:
        names.check_served(args.name, e, robot.info)
        with Interrupts() as ctrl_c:  # from here on, Ctrl-C cancels the goal
            try:
                handle = robot.send_goal(
                    args.name, goal, on_feedback=lambda fb: inbox.put(("fb", fb)),
                    timeout=timeout_of(args),
                )  # fmt: skip
            except GoalRejected as err:
                print(f"goal rejected: {err}", file=sys.stderr)
                return REJECTED
            except ServiceError as err:
                print(f"rgw: {args.name}: {err.message} [{err.code}]", file=sys.stderr)
                return error_code(err.code)
            except TimeoutError:
                raise CliError(
                    f"{args.name}: the goal was not answered within {timeout_of(args):g} s",
                    TIMEOUT,
                ) from None
            view.accepted(handle.goal_id)

            def wait_result() -> None:  # on a thread, so Ctrl-C can cancel the goal now
                try:
                    inbox.put(("res", handle.result()))
                except Exception as err:
                    inbox.put(("err", err))

            threading.Thread(target=wait_result, daemon=True).start()
            try:
                return _follow(args, view, handle, inbox, ctrl_c)
            finally:
                view.close()


class Interrupts:
    """Ctrl-C counted by a signal handler, so one that comes at any moment (even while
    the goal is being sent) cancels the goal instead of leaving it running."""

    def __init__(self) -> None:
        self.count = 0
        self.seen = 0
        self._old: Any = None

    def __enter__(self) -> Interrupts:
        self._old = signal.signal(signal.SIGINT, self._on)
        return self

    def __exit__(self, *exc: object) -> None:
        signal.signal(signal.SIGINT, self._old)

    def _on(self, *_: object) -> None:
        self.count += 1

    def new(self) -> bool:
        fresh = self.count > self.seen
        self.seen = self.count
        return fresh


def _follow(
    args: argparse.Namespace,
    view: View,
    handle: Any,
    inbox: queue.Queue[Any],
    ctrl_c: Interrupts,
) -> int:
    deadline = None if args.timeout is None else time.monotonic() + args.timeout
    timed_out = False
    while True:
        if ctrl_c.new():
            if view.canceling:
                view.note("rgw: interrupted again; the goal may still be canceling")
                return CANCELED
            view.note("canceling...")
            view.canceling = True
            handle.cancel(timeout=timeout_of(args))
        try:
            kind, item = inbox.get(timeout=0.05)
        except queue.Empty:
            if deadline is not None and time.monotonic() > deadline and not view.canceling:
                timed_out = True
                view.note(f"no result within {args.timeout:g} s: canceling...")
                view.canceling = True
                handle.cancel(timeout=5.0)
            continue
        if kind == "fb":
            view.feedback(item)
        elif kind == "err":
            raise item
        else:
            _drain(view, inbox)
            return _outcome(view, item, timed_out)


def _drain(view: View, inbox: queue.Queue[Any]) -> None:
    """Feedback and the result travel apart: show feedback that is just behind."""
    while True:
        try:
            kind, item = inbox.get(timeout=0.05)
        except queue.Empty:
            return
        if kind == "fb":
            view.feedback(item)


def _outcome(view: View, res: Any, timed_out: bool) -> int:
    ok, msg = verdict(res.result)
    status = STATUS_NAMES.get(res.status, str(res.status))
    why = f": {msg}" if msg else ""
    if res.status == STATUS_SUCCEEDED and ok is not False:
        view.finished(f"SUCCEEDED{why}", res)
        return OK
    if res.status == STATUS_CANCELED:
        view.finished(f"CANCELED{why}", res)
        return TIMEOUT if timed_out else CANCELED
    if res.status == STATUS_SUCCEEDED:  # success: false under SUCCEEDED (before issue 10)
        view.finished(f"FAILED (success: false){why}", res)
        return FAILED
    view.finished(f"{status}{why}", res)
    return TIMEOUT if timed_out else FAILED
