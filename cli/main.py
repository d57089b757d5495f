"""`gmpp`: the GeoMatch++ toolkit command line. Each command group lives in its own module."""

from __future__ import annotations

import typer

from cli import assets, dataset, demo, experiment, generate, simulate, synthesize, train, view, zoo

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
app.command("train")(train.train)
app.add_typer(zoo.app, name="zoo")
app.command("generate")(generate.generate)
app.command("eval")(generate.evaluate)
app.command("view")(view.view)
app.add_typer(experiment.app, name="experiment")


def main() -> None:
    app()


if __name__ == "__main__":
    main()
