"""The ``rollerwalk`` command line."""

from __future__ import annotations

import logging
from pathlib import Path

import typer
from rich.console import Console
from rich.table import Table

from rwlink.errors import ConfigError

app = typer.Typer(add_completion=False, no_args_is_help=True,
                  help="rollerwalk: co-simulation of a wheeled-legged ANYmal.")
console = Console(stderr=True)


@app.command()
def run(
    mission: str = typer.Argument("stand", help="A built-in mission's name or a mission YAML."),
    mode: str | None = typer.Option(None, help="lockstep | realtime (default: the mission's)"),
    seed: int | None = typer.Option(None, help="Random seed (default: the mission's)."),
    duration: float | None = typer.Option(None, help="Sim duration in s."),
    out: Path = typer.Option(Path("runs"), help="Folder for run folders."),
    actuators: str | None = typer.Option(None, help="emulated | ideal"),
    quiet: bool = typer.Option(False, help="No progress display."),
    viewer: str = typer.Option("none", help="Live dashboard: none | spawn (a native viewer) "
                               "| serve (a Rerun gRPC server on 127.0.0.1:9876 to connect a "
                               "viewer to) | web (that server and a web viewer on "
                               "127.0.0.1:9090 to open in a browser)."),
    dashboard: bool | None = typer.Option(None, "--dashboard/--no-dashboard",
                                             help="Record recording.rrd (default: on)."),
    fault: list[str] = typer.Option([], "--fault", help="A fault to inject, e.g. "  # noqa: B008
                                    "'can.frame_loss bus=LF p=0.3 at=4 for=1' (repeatable; "
                                    "added to the mission's faults; `rollerwalk faults` "
                                    "lists the types)."),
) -> None:
    """Launch a mission, supervise it, write its run folder; exit 0 if report.ok."""
    from mission.config import load_mission
    from mission.fault_plan import check_faults, check_launchable, with_faults
    from mission.launcher import Launcher
    from mission.progress import Progress

    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    try:
        cfg = load_mission(mission, mode=mode, seed=seed, duration_s=duration,
                           actuators=actuators, dashboard=dashboard)
        cfg = with_faults(cfg, fault)
        check_faults(cfg)
        check_launchable(cfg)
        from mission.launch import VIEWERS
        if viewer not in VIEWERS:
            raise ConfigError(f"--viewer {viewer!r}; valid: {', '.join(VIEWERS)}")
        from mission.user_nodes import preflight
        preflight(cfg)  # the mission's user classes load and implement their interface
    except ConfigError as e:
        console.print(f"[red]invalid mission:[/] {e}")
        raise typer.Exit(2) from None
    if viewer == "spawn":
        from mission.view import has_display, no_display_message

        if not has_display():
            console.print(f"[red]{no_display_message('rollerwalk run ... --viewer web')}[/]")
            raise typer.Exit(2)
    elif viewer == "web":
        from mission.launch import WEB_VIEWER_URL

        console.print(f"live dashboard: open {WEB_VIEWER_URL} once the run starts")
    with Progress(cfg.name, cfg.duration_s, enabled=not quiet) as progress:
        report, run_dir = Launcher(cfg, out, progress, viewer).run()
    status = "[green]ok[/]" if report["ok"] else f"[red]failed:[/] {report['failure_reason']}"
    rtf = report.get("rtf")
    console.print(f"{cfg.name}: {status}  sim {report['sim_time_s'] or 0:.2f} s  "
                  f"rtf {rtf if rtf is None else round(rtf, 2)}  falls {report['falls']}")
    console.print(f"run folder: {run_dir}")
    raise typer.Exit(0 if report["ok"] else 1)


@app.command()
def missions() -> None:
    """List the built-in missions."""
    import yaml

    from mission.config import builtin_missions

    t = Table("mission", "duration", "description")
    for name, path in sorted(builtin_missions().items()):
        data = yaml.safe_load(path.read_text()) or {}
        t.add_row(name, f"{data.get('duration_s', '')} s", str(data.get("description", "")))
    Console().print(t)


@app.command()
def faults() -> None:
    """List the fault types: layer, target, parameters with defaults, what should detect
    each and the safety policy's reaction."""
    from faults.catalogue import CATALOGUE

    t = Table("type", "target", "trigger", "parameters (default)", "detected by", "reaction",
              "what it is")
    for ft in CATALOGUE:
        params = ", ".join(f"{p.name}={p.default}" + ("" if p.unit == "-" else f" {p.unit}")
                           + (f" ({'|'.join(p.choices)})" if p.choices else "")
                           for p in ft.params)
        trigger = "at|event, for" + (", p|rate" if ft.windowed else "")
        within = f" (<= {ft.detect_within_s:g} s)" if ft.detect_within_s else ""
        t.add_row(ft.key, ft.target, trigger, params or "-",
                  (ft.detected_by or "undetectable: ridden through") + within, ft.reaction,
                  ft.doc)
    Console(width=200).print(t)


@app.command()
def view(
    run_dir: Path = typer.Argument(..., help="A run folder (or its recording.rrd)."),
    web: bool = typer.Option(False, "--web", help="Serve it to Rerun's web viewer and print "
                             "the address to open (no display needed); Ctrl-C stops it."),
    screenshot: Path | None = typer.Option(
        None, "--screenshot", metavar="DIR", help="Write PNGs of the dashboard (default "
        "layout and each tab) to DIR with headless Chromium; no display needed."),
    web_port: int = typer.Option(9090, help="--web: the web viewer's port (127.0.0.1)."),
    grpc_port: int = typer.Option(9876, help="--web: the recording's gRPC port (127.0.0.1)."),
) -> None:
    """Open a run's Rerun recording in the viewer (native, --web, or --screenshot DIR)."""
    from mission.view import NoDisplayError, WebViewer, recording_path, screenshots
    from mission.view import view as open_view

    try:
        rrd = recording_path(run_dir)
        if screenshot is not None:
            from mission.dashboard.screenshot import ScreenshotError

            try:
                paths = screenshots(run_dir, screenshot)
            except ScreenshotError as e:
                console.print(f"[red]screenshots failed:[/] {e}")
                raise typer.Exit(1) from None
            for path in paths:
                console.print(str(path))
            return
        if web:
            import signal

            def _interrupt(*_: object) -> None:
                raise KeyboardInterrupt

            signal.signal(signal.SIGTERM, _interrupt)  # a kill stops the viewer too
            with WebViewer(rrd, web_port, grpc_port) as server:
                console.print(f"serving {rrd} to the Rerun web viewer: open {server.url}\n"
                              "(Ctrl-C stops it)")
                try:
                    server.wait()
                except KeyboardInterrupt:
                    console.print("stopped")
            return
        open_view(run_dir)
    except FileNotFoundError as e:
        console.print(f"[red]{e}[/]")
        raise typer.Exit(2) from None
    except NoDisplayError as e:
        console.print(f"[red]{e}[/]")
        raise typer.Exit(2) from None
    except RuntimeError as e:  # the web viewer did not start (e.g. a port in use)
        console.print(f"[red]{e}[/]")
        raise typer.Exit(1) from None


@app.command()
def teleop(
    run_dir: Path = typer.Argument(..., help="The folder of a running mission."),
    forward: float = typer.Option(0.0, help="Forward speed, m/s (|v| <= 4.5)."),
    yaw_rate: float = typer.Option(0.0, help="Yaw rate, rad/s (|w| <= 1.5)."),
    duration: float = typer.Option(2.0, help="How long to send it, s (wall)."),
    rate_hz: float = typer.Option(20.0, help="Send rate, Hz."),
) -> None:
    """Drive a running mission live: send a velocity command, then zero."""
    from mission.teleop import drive

    try:
        sent = drive(run_dir, forward, yaw_rate, duration, rate_hz)
    except ConfigError as e:
        console.print(f"[red]{e}[/]")
        raise typer.Exit(2) from None
    console.print(f"sent {sent} commands to {run_dir}")


if __name__ == "__main__":
    app()
