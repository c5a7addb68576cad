"""The ``graspcycle`` command line."""

from __future__ import annotations

import importlib
import pkgutil
from pathlib import Path
from typing import Annotated

import typer

from proto import keys

app = typer.Typer(
    help="graspcycle: a humanoid robot that learns a grasp from one human demonstration and reproduces it.",
    no_args_is_help=True,
    add_completion=False,
)


def benchmarks() -> list[str]:
    """Names of the benchmark scripts in ``bench/``."""
    import bench

    return sorted(m.name for m in pkgutil.iter_modules(bench.__path__) if m.name != "common")


@app.command()
def up(
    services: Annotated[
        str,
        typer.Option(help="comma-separated services to start (names under services/ or dotted module paths)"),
    ] = ",".join(keys.SERVICES),
    robot: Annotated[str, typer.Option(help="robot name; several robots share a router by name")] = keys.DEFAULT_ROBOT,
    data_dir: Annotated[Path, typer.Option(help="data folder (library database, learner outbox)")] = Path("data"),
    router: Annotated[
        str | None, typer.Option(help="use the zenoh router at this endpoint instead of starting one")
    ] = None,
    listen: Annotated[str, typer.Option(help="endpoint of the router that up starts")] = "tcp/127.0.0.1:7447",
    viewer: Annotated[str, typer.Option(help="Rerun viewer: spawn, web, save or none")] = "none",
    save: Annotated[Path | None, typer.Option(help="the .rrd file for --viewer save")] = None,
    restart: Annotated[bool, typer.Option(help="restart a service that dies, with backoff")] = True,
    zenoh_credentials: Annotated[
        Path | None,
        typer.Option(
            help="user:password file: the router admits only these users, the services use the first",
            exists=True,
            dir_okay=False,
        ),
    ] = None,
) -> None:
    """Start the stack locally: a zenoh router and every service as a child process. Ctrl-C stops it."""
    from graspcycle.launcher import VIEWER_MODES, Stack, run_stack

    if viewer not in VIEWER_MODES:
        raise typer.BadParameter(f"must be one of {', '.join(VIEWER_MODES)}", param_hint="--viewer")
    if viewer == "save" and save is None:
        raise typer.BadParameter("--viewer save needs --save FILE.rrd", param_hint="--save")
    names = [s.strip() for s in services.split(",") if s.strip()]
    try:
        stack = Stack(
            names, robot=robot, data_dir=data_dir, router=router, listen=listen, viewer=viewer, save_path=save,
            restart=restart,
            zenoh_credentials=zenoh_credentials,
        )
    except ValueError as exc:
        raise typer.BadParameter(str(exc)) from exc
    raise typer.Exit(run_stack(stack))


@app.command()
def bench(
    name: Annotated[str, typer.Argument(help="benchmark name (a script in bench/); 'list' lists them")],
    seed: Annotated[int, typer.Option(help="random seed")] = 0,
    quick: Annotated[bool, typer.Option("--quick", help="a small smoke run (CI)")] = False,
) -> None:
    """Run a benchmark; it writes bench/results/NAME.json."""
    available = benchmarks()
    if name == "list":
        typer.echo("\n".join(available))
        return
    if name not in available:
        raise typer.BadParameter(f"unknown benchmark {name!r}; available: {', '.join(available)}")
    module = importlib.import_module(f"bench.{name}")
    argv = ["--seed", str(seed)] + (["--quick"] if quick else [])
    raise typer.Exit(module.main(argv))


if __name__ == "__main__":
    app()
