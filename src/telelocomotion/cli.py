"""The ``telelocomotion`` command."""

from __future__ import annotations

import typer
from rich.console import Console
from rich.table import Table

from telelocomotion import HUMAN, TELLO, __version__
from telelocomotion.similarity import Quantity, scale

app = typer.Typer(
    add_completion=False,
    no_args_is_help=True,
    help="Human whole-body dynamic telelocomotion of bipedal robots (ICRA 2023).",
)
console = Console()


def _version(value: bool) -> None:
    if value:
        console.print(f"telelocomotion {__version__}")
        raise typer.Exit()


@app.callback()
def main(
    version: bool = typer.Option(
        False, "--version", callback=_version, is_eager=True, help="Print the version and exit."
    ),
) -> None:
    """Human whole-body dynamic telelocomotion of bipedal robots."""


@app.command()
def params() -> None:
    """Print the paper's body parameters (Table paramtable) and the derived scales."""
    table = Table(title="Reduced-order model parameters (Table paramtable)")
    table.add_column("parameter")
    for body in (HUMAN, TELLO):
        table.add_column(body.name, justify="right")
    table.add_column("ratio", justify="right")
    rows = [
        ("mass (kg)", "mass_kg"),
        ("CoM height (m)", "com_height_m"),
        ("natural frequency (1/s)", "omega"),
        ("foot length (m)", "foot_length_m"),
        ("foot width (m)", "foot_width_m"),
    ]
    for label, attr in rows:
        h, r = getattr(HUMAN, attr), getattr(TELLO, attr)
        table.add_row(label, f"{h:.2f}", f"{r:.2f}", f"{h / r:.2f}")
    console.print(table)
    push = scale(30.0, Quantity.FORCE, frm=TELLO, to=HUMAN)
    console.print(f"A 30 N push on {TELLO.name} is {push:.1f} N on the {HUMAN.name} pilot.")
