"""The ``graspcycle`` command line."""

from __future__ import annotations

import importlib
import pkgutil
from pathlib import Path
from typing import Annotated

import typer

from graspcycle.launcher import RERUN_GRPC_PORT, VIEWER_MODES, Viewer, stack_token
from proto import keys
from services.library.cli import app as library_app

app = typer.Typer(
    help="graspcycle: a humanoid robot that learns a grasp from one human demonstration and reproduces it.",
    no_args_is_help=True,
    add_completion=False,
)


BENCH_HELPERS = ("common", "demos", "table")
"""Modules in ``bench/`` that benchmarks share, not benchmarks themselves."""


def benchmarks() -> list[str]:
    """Names of the benchmark scripts in ``bench/``."""
    import bench

    return sorted(m.name for m in pkgutil.iter_modules(bench.__path__) if m.name not in BENCH_HELPERS and not m.ispkg)


ViewerMode = Annotated[
    str, typer.Option("--viewer", help=f"Rerun viewer: {', '.join(VIEWER_MODES)} (save writes --save FILE.rrd)")
]
SavePath = Annotated[Path | None, typer.Option("--save", help="the .rrd file of --viewer save", dir_okay=False)]
ViewerPort = Annotated[int, typer.Option("--viewer-port", help="gRPC port of the Rerun viewer")]
"""The viewer options of every command that runs the stack (``up``, ``demo``): use these three."""


def viewer_options(mode: str, save: Path | None, port: int) -> Viewer:
    """The launcher's Viewer for the options above (a usage error if they do not fit together)."""
    try:
        return Viewer(mode, save, grpc_port=port)
    except ValueError as exc:
        raise typer.BadParameter(str(exc), param_hint="--viewer") from None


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
    viewer: ViewerMode = "none",
    save: SavePath = None,
    viewer_port: ViewerPort = RERUN_GRPC_PORT,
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
    from graspcycle.launcher import Stack, run_stack

    names = [s.strip() for s in services.split(",") if s.strip()]
    try:
        stack = Stack(
            names, robot=robot, data_dir=data_dir, router=router, listen=listen,
            viewer=viewer_options(viewer, save, viewer_port), restart=restart,
            zenoh_credentials=zenoh_credentials,
        )
    except ValueError as exc:
        raise typer.BadParameter(str(exc)) from exc
    raise typer.Exit(run_stack(stack))


@app.command()
def demo(
    viewer: ViewerMode = "none",
    save: SavePath = None,
    viewer_port: ViewerPort = RERUN_GRPC_PORT,
    data_dir: Annotated[
        Path | None, typer.Option(help="data folder (library, outbox, log); default: a fresh temporary folder")
    ] = None,
    seed: Annotated[int, typer.Option(help="seed of the demonstrations and the simulator")] = 0,
    report: Annotated[Path | None, typer.Option("--json", help="also write the report as JSON here")] = None,
    verbose: Annotated[bool, typer.Option("--verbose", help="print the services' log lines too")] = False,
) -> None:
    """Run the whole cycle headless: demonstrate, learn, store, grasp three objects, learn a second type,
    update the first. Prints a report; exit code 0 only if every step succeeded."""
    from rich.console import Console

    from graspcycle.demo import DemoConfig, render, run_demo, write_json

    console = Console()
    config = DemoConfig(data_dir=data_dir, viewer=viewer_options(viewer, save, viewer_port), seed=seed,
                        verbose=verbose)
    with console.status("graspcycle demo") as status:
        def say(line: str) -> None:
            if line.startswith("▶"):
                status.update(f"graspcycle demo: {line[2:]} …")
            else:
                console.print(line, highlight=False, markup=False)

        result = run_demo(config, say)
    render(result, console)
    if report is not None:
        write_json(result, report)
    raise typer.Exit(0 if result.ok else 1)


@app.command(context_settings={"allow_extra_args": True, "ignore_unknown_options": True})
def bench(
    ctx: typer.Context,
    name: Annotated[str, typer.Argument(
        help="benchmark name (a script in bench/); 'list' lists them; 'table' prints the README's benchmark "
             "table from bench/results (with --out README.md: rewrites its bench-table section)")],
    seed: Annotated[int, typer.Option(help="random seed")] = 0,
    quick: Annotated[bool, typer.Option("--quick", help="a small smoke run (CI)")] = False,
    out: Annotated[Path | None, typer.Option("--out", help="where to write the JSON instead", dir_okay=False)] = None,
) -> None:
    """Run a benchmark; it writes bench/results/NAME.json (or --out). Further options go to the
    benchmark's own parser (e.g. `graspcycle bench executor --lockstep`, `graspcycle bench perception
    --every 3 --jobs 2`; `python -m bench.NAME --help` lists them)."""
    available = benchmarks()
    if name == "list":
        typer.echo("\n".join(available))
        return
    if name == "table":
        from bench import table

        try:
            raise typer.Exit(table.main(out))
        except ValueError as e:
            raise typer.BadParameter(str(e)) from None
    if name not in available:
        raise typer.BadParameter(f"unknown benchmark {name!r}; available: {', '.join(available)}")
    module = importlib.import_module(f"bench.{name}")
    argv = ["--seed", str(seed)] + (["--quick"] if quick else []) + (["--out", str(out)] if out else []) + ctx.args
    raise typer.Exit(module.main(argv))


LIBRARY_URL = typer.Option(envvar="GC_LIBRARY_URL", help="library base URL")
LIBRARY_TOKEN = typer.Option(
    envvar="GC_LIBRARY_TOKEN", help="library bearer token (write scope); default: the local stack's DATA_DIR/stack-token"
)


@app.command()
def learn(
    files: Annotated[list[Path], typer.Argument(help="recordings: .c3d or Qualisys .tsv exports")],
    mapping: Annotated[Path, typer.Option(help="marker-mapping JSON file (see README, 'Learner: marker mapping')")],
    library_url: Annotated[str, LIBRARY_URL] = "http://127.0.0.1:8000",
    token: Annotated[str, LIBRARY_TOKEN] = "",
    data_dir: Annotated[Path, typer.Option(help="data folder (learner outbox)")] = Path("data"),
    hand_length: Annotated[float | None, typer.Option(help="subject hand length in metres (overrides the mapping)")] = None,
    label: Annotated[str | None, typer.Option(help="grasp type shown in every file (default: classify)")] = None,
) -> None:
    """Learn every grasp in recorded demonstrations and store them in the library."""
    from services.learner.cli import learn_files
    from services.learner.mocap import MocapError

    try:
        code = learn_files(files, mapping, library_url, token or stack_token(data_dir), data_dir, hand_length, label)
    except MocapError as exc:
        raise typer.BadParameter(str(exc), param_hint="--mapping") from exc
    raise typer.Exit(code)


@app.command()
def bootstrap(
    library_url: Annotated[str, LIBRARY_URL] = "http://127.0.0.1:8000",
    token: Annotated[str, LIBRARY_TOKEN] = "",
    data_dir: Annotated[Path, typer.Option(help="data folder (demonstrator recordings, learner outbox)")] = Path("data"),
    seed: Annotated[int, typer.Option(help="random seed of the demonstrations")] = 0,
    force: Annotated[bool, typer.Option("--force", help="add the starter set even if the library is not empty")] = False,
) -> None:
    """Fill an empty library with the twelve Table 8.2 grasp types, learned from demonstrator mocap files."""
    from services.learner.cli import bootstrap as run_bootstrap

    raise typer.Exit(run_bootstrap(library_url, token or stack_token(data_dir), data_dir, seed, force))


@app.command()
def grasp(
    object_id: Annotated[str, typer.Option("--object", help="object id as perceived, e.g. cylinder_medium")],
    grasp_type: Annotated[str, typer.Option("--type", help="grasp type (the newest primitive of it is used)")] = "",
    primitive: Annotated[str, typer.Option("--primitive", help="primitive NAME, NAME@ALIAS or NAME@VERSION")] = "",
    servo: Annotated[bool, typer.Option("--servo/--no-servo", help="visual servoing in the last phase")] = True,
    coupling: Annotated[bool, typer.Option("--coupling/--no-coupling", help="distance coupling (Eq 7.10)")] = True,
    robot: Annotated[str, typer.Option(help="robot name")] = keys.DEFAULT_ROBOT,
    router: Annotated[str, typer.Option(help="zenoh router endpoint")] = "",
    timeout_s: Annotated[float, typer.Option(help="wait this long for the result (s)")] = 180.0,
) -> None:
    """Ask the executor to grasp an object; prints the GraspResult (exit code 1 on failure)."""
    import uuid

    from proto import GraspRequest, GraspResult, bus

    if bool(grasp_type) == bool(primitive):
        raise typer.BadParameter("give exactly one of --type and --primitive")
    request = GraspRequest(request_id=uuid.uuid4().hex[:12], object_id=object_id, grasp_type=grasp_type,
                           primitive=primitive, servo=servo, coupling=coupling)
    session = bus.open_session([router or bus.DEFAULT_ENDPOINT])
    try:
        result = bus.request(session, keys.executor_grasp(robot), request, GraspResult, timeout_s=timeout_s)
    except bus.QueryError as exc:
        typer.echo(f"grasp {request.request_id}: {exc}", err=True)
        raise typer.Exit(2) from exc
    finally:
        session.close()
    verdict = "success" if result.success else f"failed in {result.phase}: {result.reason}"
    typer.echo(f"grasp {result.request_id}: {verdict}; final hand error {result.final_hand_error_m * 1e3:.1f} mm; "
               f"{result.duration_s:.1f} s; {result.detail}")
    raise typer.Exit(0 if result.success else 1)


app.add_typer(library_app, name="library", help="The primitive store: migrations and API tokens.")

if __name__ == "__main__":
    app()
