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
) -> None:
    """Launch a mission, supervise it, write its run folder; exit 0 if report.ok."""
    from mission.config import load_mission
    from mission.launcher import Launcher
    from mission.progress import Progress

    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    try:
        cfg = load_mission(mission, mode=mode, seed=seed, duration_s=duration,
                           actuators=actuators)
    except ConfigError as e:
        console.print(f"[red]invalid mission:[/] {e}")
        raise typer.Exit(2) from None
    with Progress(cfg.name, cfg.duration_s, enabled=not quiet) as progress:
        report, run_dir = Launcher(cfg, out, progress).run()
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


if __name__ == "__main__":
    app()
