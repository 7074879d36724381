"""``ridepsd identify``: the vehicle learned from a reference run.

Reads a record (CSV ``time_s,speed_mps,<channel>,...``, or a measured bag when the ROS
package is installed), cuts it into identification sections
(:data:`ridepsd.estimation.identify.IDENTIFICATION_SECTIONS`: 400 m, car-body segments
of 100 m), identifies the vehicle against the base model and writes ``params.toml`` (the
identified vehicle, for every ``--params``: predictor, node, bag analysis, estimate),
``identification.json`` and ``identification.png`` (measured vs identified vs base band
spectra per channel) in ``--out``.

``--reference SECTIONS:A_V`` gives the known roughness of identification sections
(``0-4:0.54``: sections 0 to 4 have A_v 0.54 cm² rad/m; repeatable); the others' roughness
is estimated with the vehicle.
"""

from __future__ import annotations

import argparse
import dataclasses
from importlib.metadata import entry_points
from pathlib import Path

from ridepsd.app import arguments as opts
from ridepsd.model.params import monitor_parameters

__all__ = ["HELP", "add_arguments", "main", "parse_references"]

HELP = "the vehicle's parameters from a reference run"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The command's options on ``parser``."""
    parser.add_argument("record", help="reference run: record CSV or a measured bag")
    parser.add_argument("--out", required=True, help="folder for params.toml and the report")
    parser.add_argument(
        "--reference",
        action="append",
        default=[],
        metavar="SECTIONS:A_V",
        help="known roughness of identification sections, e.g. 0-4:0.54 (repeatable); "
        "without any, every section's roughness is estimated",
    )
    parser.add_argument("--params", help="base parameter file (TOML); default: monitor parameters")
    parser.add_argument("--model", choices=["fixed", "moving"], default="moving")
    parser.add_argument("--spectrum", default="fra4", help="configured spectrum (default fra4)")
    parser.add_argument("--noise", help="sensor noise floors, 'channel=(m/s^2)^2/Hz,...'")
    parser.add_argument(
        "--section-length-m",
        type=float,
        default=None,
        help="identification section length (default 400 m)",
    )


def parse_references(texts, n_sections: int, reference_a_v: float) -> list:
    """Per identification section its known theta (A_v / the spectrum's) or None, from
    ``FIRST[-LAST]:A_V`` items; ValueError naming a bad item."""
    thetas = [None] * n_sections
    for text in texts:
        span, sep, value = text.partition(":")
        first, _, last = span.partition("-")
        try:
            a_v = float(value)
            lo, hi = int(first), int(last or first)
        except ValueError:
            raise ValueError(f"--reference {text!r}: expected FIRST[-LAST]:A_V") from None
        if not sep or not a_v > 0 or lo < 0 or hi < lo:
            raise ValueError(f"--reference {text!r}: expected FIRST[-LAST]:A_V with A_V > 0")
        if hi >= n_sections:
            raise ValueError(
                f"--reference {text!r}: the reference run has sections 0-{n_sections - 1}"
            )
        for k in range(lo, hi + 1):
            thetas[k] = a_v / reference_a_v
    return thetas


def _read_sections(path: str, options):
    """(sections, noise floors found in the file) of a CSV record or, through the entry
    point group ``ridepsd.section_readers``, of a bag."""
    from ridepsd.estimation.records import read_csv
    from ridepsd.estimation.spectra import section_spectra

    source = Path(path)
    if not source.exists():
        raise ValueError(f"{path}: no such file or folder")
    if source.is_file() and source.suffix.lower() == ".csv":
        return section_spectra(read_csv(source), options), {}
    for entry in entry_points(group="ridepsd.section_readers"):
        reader = entry.load()
        if reader.accepts(source):
            return reader.sections(source, options)
    raise ValueError(f"{path}: neither a record CSV nor a bag this installation can read")


def main(args) -> int:
    """Run the command; returns the exit code (errors raise ValueError)."""
    from ridepsd.estimation.identify import IDENTIFICATION_SECTIONS, identify_vehicle
    from ridepsd.estimation.roughness import EstimatorOptions

    params = opts.parameters(args.params, monitor_parameters)
    sections_options = IDENTIFICATION_SECTIONS
    if args.section_length_m is not None:
        if not args.section_length_m > 0:
            raise ValueError(f"--section-length-m {args.section_length_m!r}: need > 0")
        sections_options = dataclasses.replace(
            sections_options, section_length_m=args.section_length_m
        )
    sections, noise_found = _read_sections(args.record, sections_options)
    # the file's own noise floors (a bag's sensor settings) unless given
    noise = (
        opts.noise(args.noise) if args.noise is not None else {**opts.noise(None), **noise_found}
    )
    estimator = EstimatorOptions(spectrum=args.spectrum, noise_psd=noise)
    thetas = parse_references(args.reference, len(sections), estimator.track.roughness)
    print(
        f"{args.record}: {len(sections)} identification sections of "
        f"{sections_options.section_length_m:g} m, "
        f"{sum(t is not None for t in thetas)} of known roughness"
    )
    found = identify_vehicle(
        sections, opts.gains(args.model, params), params, thetas=thetas, estimator=estimator
    )
    written = found.write(args.out)
    print("\n".join(found.lines()))
    print("wrote " + ", ".join(str(p) for p in written))
    return 0
