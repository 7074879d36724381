"""Benchmark: vehicle identification, the fault window, and the predictor for a learned car.

- identification of a 2.4 km reference run (40, 110, 200 km/h; three channels, or
  ``--channels``; the roughness known), CPU and wall time, median of ``--runs``;
- the fault diagnosis in service, one BLAS thread as the node runs it: per 200 m
  section the evidence (each element's profile over its factor grid, the
  transmissibility's model at the grid) and the window's update (adding the sections'
  evidence, the test, the naming), CPU per call, medians;
- with ``--predictor``: the predictor's cold start (default grid, ``--jobs`` processes,
  empty caches) for the identified car and for the drawing's, interleaved ``--runs``
  times in the same run: medians and the median of the paired ratios.

    .venv/bin/python scripts/bench_identification.py [--runs 3] [--predictor] [--jobs 2]
        [--channels body_acc,body_front_acc,bogie1_acc,bogie1_front_acc,wheel1_acc]
"""

import argparse
import json
import statistics
import tempfile
import time
import warnings

from threadpoolctl import threadpool_limits

from ridepsd import monitor_parameters
from ridepsd.errors import IdentificationWarning
from ridepsd.estimation.diagnosis import learned_options
from ridepsd.estimation.identify import IDENTIFICATION_SECTIONS, identify_vehicle
from ridepsd.estimation.models import moving_gains
from ridepsd.estimation.parametric import apply_factors
from ridepsd.estimation.roughness import EstimatorOptions, estimate_section
from ridepsd.estimation.spectra import section_spectra
from ridepsd.estimation.synthesis import DEFAULT_NOISE_PSD, RouteSection, synthesize_route

CHANNELS = ("body_acc", "bogie1_acc", "wheel1_acc")
REFERENCE_SPEEDS_KMH = (40, 110, 200)
CAR = {"body_mass": 1.08, "secondary_damping": 0.85, "primary_stiffness": 0.9}


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--sections", type=int, default=20, help="route sections timed")
    parser.add_argument("--predictor", action="store_true")
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--channels", default=",".join(CHANNELS))
    args = parser.parse_args()
    channels = tuple(args.channels.split(","))
    base = monitor_parameters()
    car = apply_factors(base, CAR)
    noise = {c: DEFAULT_NOISE_PSD[c] for c in channels}
    estimator = EstimatorOptions(noise_psd=noise)
    thetas = (1.2, 0.5, 2.0, 0.8, 1.5, 0.6)
    route = [
        RouteSection(v / 3.6, thetas[2 * i + k])
        for i, v in enumerate(REFERENCE_SPEEDS_KMH)
        for k in range(2)
    ]
    record, truth = synthesize_route(
        route,
        moving_gains(car),
        channels=channels,
        noise_psd=noise,
        section_length_m=400.0,
        seed=1,
        phase=(car, None),
    )
    sections = section_spectra(record, IDENTIFICATION_SECTIONS)
    base_gains = moving_gains(base)
    for v in REFERENCE_SPEEDS_KMH:  # the base model's solves, outside the timed identification
        base_gains(v / 3.6)
    cpu, wall = [], []
    for _ in range(args.runs):
        start, clock = time.process_time(), time.perf_counter()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", IdentificationWarning)
            found = identify_vehicle(
                sections, base_gains, base, thetas=truth.theta, estimator=estimator
            )
        cpu.append(time.process_time() - start)
        wall.append(time.perf_counter() - clock)
    out = {"identify_cpu_s": statistics.median(cpu), "identify_wall_s": statistics.median(wall)}
    options = learned_options(found.identification_table(), estimator)
    gains = moving_gains(found.params)
    service = [RouteSection(160 / 3.6, thetas[k % 6]) for k in range(args.sections)]
    record, _ = synthesize_route(
        service, moving_gains(car), channels=channels, noise_psd=noise, seed=2, phase=(car, None)
    )
    spectra = section_spectra(record)
    gains(160 / 3.6)
    evidence_cpu, window_cpu, section_cpu, previous = [], [], [], []
    with threadpool_limits(1):
        for section in spectra:
            start = time.process_time()
            estimate = estimate_section(
                section, gains, found.params, options, previous=tuple(previous[-4:])
            )
            section_cpu.append(time.process_time() - start)
            start = time.process_time()
            evidence = options.reference.evidence(section, gains, found.params, options)
            evidence_cpu.append(time.process_time() - start)
            window = [e.evidence for e in previous[-4:]] + [evidence]
            start = time.process_time()
            for _ in range(20):
                options.reference.diagnose(window, options.fault_false_alarm / 2)
            window_cpu.append((time.process_time() - start) / 20)
            previous.append(estimate)
    out |= {
        "section_estimate_cpu_ms": 1e3 * statistics.median(section_cpu),
        "evidence_cpu_ms": 1e3 * statistics.median(evidence_cpu),
        "window_update_cpu_ms": 1e3 * statistics.median(window_cpu),
    }
    if args.predictor:
        from ridepsd.online.predictor import Predictor

        # interleaved, so that a drift of the machine's speed hits both alike
        times = {"identified": [], "drawing": []}
        for _ in range(args.runs):
            for name, params in (("drawing", base), ("identified", found.params)):
                start = time.perf_counter()
                Predictor(params, cache_dir=tempfile.mkdtemp(prefix="ridepsd-bench-")).prepare(
                    jobs=args.jobs
                )
                times[name].append(time.perf_counter() - start)
        for name, values in times.items():
            out[f"cold_start_{name}_s"] = statistics.median(values)
        out["cold_start_ratio"] = statistics.median(
            a / b for a, b in zip(times["identified"], times["drawing"], strict=True)
        )
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
