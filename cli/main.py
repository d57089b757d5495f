"""`gmpp`: the GeoMatch++ toolkit command line. Each command group lives in its own module."""

from __future__ import annotations

import sys

import typer

from cli import assets, common, dataset, demo, experiment, generate, rebuild, simulate, synthesize, train, view, zoo

app = typer.Typer(
    help="gmpp: multi-embodiment dexterous grasping with GeoMatch++ (data, models, pybullet evaluation).",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)
app.add_typer(assets.app, name="assets")
app.command("demo")(demo.demo)
app.command("preprocess")(dataset.preprocess)
app.command("info")(dataset.info)
app.command("validate")(dataset.validate)
app.command("simulate")(simulate.simulate)
app.command("synthesize")(synthesize.synthesize)
app.command("rebuild")(rebuild.rebuild)
app.command("train")(train.train)
app.add_typer(zoo.app, name="zoo")
app.command("generate")(generate.generate)
app.command("eval")(generate.eval_command)
app.command("view")(view.view)
app.add_typer(experiment.app, name="experiment")


def main() -> None:
    """Run gmpp. A usage error (a bad option value, an unknown or missing option) prints one `error:` line on stderr
    and exits with code 2, like the library's own errors, instead of typer's usage box."""
    try:
        code = app(prog_name="gmpp", standalone_mode=False)
    except typer.TyperException as error:
        if not hasattr(error, "format_message"):  # not a usage error
            raise
        if type(error).__name__ == "NoArgsIsHelpError":  # bare `gmpp` or `gmpp zoo`: the help is the message
            error.show()
        else:
            command = f"{error.ctx.command_path}: " if getattr(error, "ctx", None) is not None else ""
            common.print_error(f"{command}{error.format_message()}")
        sys.exit(error.exit_code)
    except typer.Abort:
        common.error_console.print("aborted")
        sys.exit(1)
    sys.exit(code if isinstance(code, int) else 0)


if __name__ == "__main__":
    main()
