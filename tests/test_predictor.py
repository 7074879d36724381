"""The speed-indexed predictor and its cache."""

import multiprocessing
import warnings

import numpy as np
import pytest

from ridepsd.errors import CacheWarning, UndampedRailWarning
from ridepsd.model.params import monitor_parameters
from ridepsd.model.spectra import spectrum_by_name
from ridepsd.online.predictor import Predictor, PredictorConfig, exact_result, speed_grid_kmh

# 5 km/h steps as on the default grid; the harmonic solver keeps the test fast
CONFIG = PredictorConfig(speeds_kmh=(90.0, 95.0, 100.0, 105.0, 110.0), solver="harmonic", n_log=600)
SMALL = PredictorConfig(speeds_kmh=(100.0, 120.0), solver="harmonic", n_log=120, f_max_hz=200.0)


@pytest.fixture(scope="module")
def params():
    """The predictor's default: the paper's parameters with a damped rail."""
    return monitor_parameters()


@pytest.fixture(scope="module")
def cache_dir(tmp_path_factory):
    return tmp_path_factory.mktemp("cache")


@pytest.fixture(scope="module")
def fresh(params, cache_dir):
    return Predictor(params, CONFIG, cache_dir=cache_dir).prepare(jobs=2)


def _same(a, b):
    for name in a.channels:
        np.testing.assert_array_equal(a.psd(name), b.psd(name))
        assert a.std(name) == b.std(name)
        assert a.channels[name].period_std == b.channels[name].period_std


def test_cached_results_are_identical_to_fresh_ones(params, fresh, cache_dir):
    warm = Predictor(params, CONFIG, cache_dir=cache_dir)
    assert warm.missing_speeds_kmh() == []
    warm.prepare()
    for kmh in (95.0, 102.5):
        _same(fresh.query(kmh / 3.6, 6), warm.query(kmh / 3.6, 6))


@pytest.mark.parametrize("damage", ["flip", "truncate", "foreign"])
def test_a_damaged_cache_file_is_reported_and_recomputed(params, tmp_path, damage):
    good = Predictor(params, SMALL, cache_dir=tmp_path).prepare()
    reference = good.query(110 / 3.6, 5)
    files = sorted(tmp_path.glob("*.npz"))
    target = files[0]
    if damage == "flip":
        data = bytearray(target.read_bytes())
        data[len(data) // 2 : len(data) // 2 + 8] = bytes(
            b ^ 0xFF for b in data[len(data) // 2 : len(data) // 2 + 8]
        )
        target.write_bytes(bytes(data))
    elif damage == "truncate":
        target.write_bytes(target.read_bytes()[: target.stat().st_size // 3])
    else:  # the other speed's file under this name
        target.write_bytes(files[1].read_bytes())
    again = Predictor(params, SMALL, cache_dir=tmp_path)
    with pytest.warns(CacheWarning, match="discarded"):
        assert len(again.missing_speeds_kmh()) == 1
    again.prepare()
    _same(reference, again.query(110 / 3.6, 5))


def test_mid_grid_speeds_are_within_1_percent_of_the_exact_computation(params, fresh):
    interpolated = fresh.query(102.5 / 3.6, 6)
    exact = exact_result(params, CONFIG, 102.5 / 3.6, 6)
    assert interpolated.settings["interpolated"]
    for name in interpolated.channels:
        a, b = interpolated.channels[name], exact.channels[name]
        # the target; the cubic blend at fixed wavenumber is exact for the
        # wheelbase filtering and the sleeper-passing harmonics, and the resonances
        # (fixed in f) move little over 5 km/h at 100 km/h
        assert a.std == pytest.approx(b.std, rel=0.01), name
        for key in ("mean", "min", "max"):
            assert getattr(a.period_std, key) == pytest.approx(
                getattr(b.period_std, key), rel=0.01
            ), (name, key)


def test_a_grid_speed_gives_the_solver_s_own_result(params, fresh):
    # the solver's public path (float64, its own frequency grid, no cache, no
    # interpolation) against the predictor at a grid speed: float32 storage moves a std by
    # 6e-8; the quadrature grids differ (the predictor's wavenumber points): 0.8 % for
    # the rail under the wheel (docs/interpolation_error.md), far less for the others
    from ridepsd.grids import frequency_grid
    from ridepsd.model.spectra import spectrum_by_name
    from ridepsd.solvers.moving import predict_moving

    speed, spectrum = 100 / 3.6, spectrum_by_name("fra4")
    grid = frequency_grid(
        CONFIG.f_min_hz,
        CONFIG.f_max_hz,
        4 * CONFIG.n_log,
        speed_mps=speed,
        sleeper_spacing_m=params.track.sleeper_spacing_m,
        discontinuities_hz=spectrum.switch_frequencies_hz(speed),
    )
    solver = predict_moving(params, speed, spectrum, grid, options=CONFIG.moving_options)
    ours = fresh.query(speed, 4)
    for name in ours.channels:
        tolerance = 0.01 if name.startswith("rail") else 0.002
        assert ours.std(name) == pytest.approx(solver.std(name), rel=tolerance), name
        assert ours.channels[name].period_std.mean == pytest.approx(
            solver.channels[name].period_std.mean, rel=tolerance
        ), name


def test_a_grid_speed_gives_the_exact_reference_of_the_interpolation_study(params, fresh):
    # exact_result (scripts/interpolation_error.py's reference) at a grid speed is the
    # grid speed's own data: the study measures interpolation only
    exact = exact_result(params, CONFIG, 100 / 3.6, 4)
    _same(fresh.query(100 / 3.6, 4), exact)


def test_a_track_class_only_changes_the_spectrum_factor(fresh):
    speed = 102.5 / 3.6
    class6, class4 = fresh.query(speed, 6), fresh.query(speed, 4)
    f = fresh.frequencies_hz
    factor = spectrum_by_name("fra4").temporal_psd_per_hz(f, speed) / spectrum_by_name(
        "fra6"
    ).temporal_psd_per_hz(f, speed)
    for name in class6.channels:
        np.testing.assert_allclose(class4.psd(name), class6.psd(name) * factor, rtol=1e-12)
    # every FRA class has the same shape (A_v only): stds scale by sqrt(A_v4 / A_v6) on
    # the long-wave part; the short-wave part is class independent, so stds do not
    assert class4.std("body_acc") / class6.std("body_acc") == pytest.approx(
        np.sqrt(0.5376 / 0.0339), rel=0.02
    )


def test_bad_queries_are_refused(params, fresh, tmp_path):
    with pytest.raises(ValueError, match="outside the precomputed grid"):
        fresh.query(150 / 3.6, 6)
    with pytest.raises(ValueError, match="FRA classes"):
        fresh.query(100 / 3.6, 7)
    with pytest.raises(ValueError, match="unknown spectrum"):
        fresh.query(100 / 3.6, "fra9")
    with pytest.raises(RuntimeError, match="prepare"):
        Predictor(params, SMALL, cache_dir=tmp_path).query(100 / 3.6, 6)


def test_precompute_resumes_where_it_stopped(params, tmp_path):
    config = PredictorConfig(**{**SMALL.__dict__, "speeds_kmh": (100.0, 120.0, 140.0)})

    def interrupt(done, total):
        raise KeyboardInterrupt  # the user stops it after the first finished speed

    with pytest.raises(KeyboardInterrupt):
        Predictor(params, config, cache_dir=tmp_path).prepare(progress=interrupt)
    resumed = []
    Predictor(params, config, cache_dir=tmp_path).prepare(
        progress=lambda done, total: resumed.append(total)
    )
    assert resumed == [2, 2]  # only the two unfinished speeds were computed
    assert Predictor(params, config, cache_dir=tmp_path).missing_speeds_kmh() == []


def _fill(directory):
    Predictor(monitor_parameters(), SMALL, cache_dir=directory).prepare()


def test_two_processes_filling_one_cache_leave_valid_files(params, tmp_path):
    context = multiprocessing.get_context("spawn")
    workers = [context.Process(target=_fill, args=(str(tmp_path),)) for _ in range(2)]
    for worker in workers:
        worker.start()
    for worker in workers:
        worker.join(timeout=120)
        assert worker.exitcode == 0
    check = Predictor(params, SMALL, cache_dir=tmp_path)
    with warnings.catch_warnings():
        warnings.simplefilter("error", CacheWarning)  # no file may be discarded
        assert check.missing_speeds_kmh() == []
    assert not list(tmp_path.glob("*.tmp"))


def test_speed_grid_text_forms():
    assert speed_grid_kmh("20:30:5") == (20.0, 25.0, 30.0)
    assert speed_grid_kmh("250,80,160") == (80.0, 160.0, 250.0)
    with pytest.raises(ValueError, match="start:stop:step"):
        speed_grid_kmh("20:10:5")


def test_the_default_predictor_damps_the_rail_and_an_undamped_one_is_warned_about(tmp_path):
    from ridepsd.model.params import default_parameters

    with warnings.catch_warnings():
        warnings.simplefilter("error", UndampedRailWarning)
        assert Predictor(config=SMALL, cache_dir=tmp_path).params == monitor_parameters()
    with pytest.warns(UndampedRailWarning, match="rail has no damping"):
        Predictor(default_parameters(), SMALL, cache_dir=tmp_path)


def test_the_monitors_rail_damping_leaves_every_channel_but_the_rail_within_0_1_percent():
    from ridepsd.model.params import default_parameters

    config = PredictorConfig(speeds_kmh=(100.0,), n_log=300)
    paper = exact_result(default_parameters(), config, 100 / 3.6, 6)
    monitor = exact_result(monitor_parameters(), config, 100 / 3.6, 6)
    for name in paper.channels:
        if name == "rail1_acc":
            # its pinned-pinned peak near 1.9 kHz is what the damping is for: the t = 0
            # std (rail seat under the wheel, a node of that mode) moves little, the
            # period statistics (wheel between sleepers) by several percent
            assert monitor.std(name) == pytest.approx(paper.std(name), rel=0.02)
            damped, undamped = monitor.channels[name], paper.channels[name]
            assert damped.period_std.mean < undamped.period_std.mean * (1 - 0.01)
            continue
        # loss factor 2 pi f beta is 5e-4 at the 50 Hz P2 resonance, where these
        # channels have their variance: a relative change of that order at most
        assert monitor.std(name) == pytest.approx(paper.std(name), rel=1e-3), name


def test_edge_strip_integrals_equal_the_trapezoid_band_weights():
    from ridepsd.grids import band_weights
    from ridepsd.online.predictor import _Strip

    rng = np.random.default_rng(1)
    f = np.sort(rng.uniform(1900.0, 2100.0, 300))
    rows = rng.uniform(0.0, 1.0, (204, 300))
    strip = _Strip(f, rows)
    for lo, hi in ((1905.3, 2000.0), (2000.0, 1950.0), (1800.0, 2200.0), (f[3], f[200])):
        # the same piecewise-linear integral by another route: equal to round-off
        np.testing.assert_allclose(
            strip.integral(lo, hi), rows @ band_weights(f, lo, hi), rtol=0, atol=1e-12 * 200
        )
    # a one-point strip (one-speed grid, no widening) adds nothing
    np.testing.assert_array_equal(_Strip(f[:1], rows[:, :1]).integral(1900.0, 2000.0), 0.0)


def _mount_tmpfs(path, options):
    """Mount a small tmpfs (needs root); False where the machine does not allow it."""
    import subprocess

    path.mkdir()
    done = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", options, "tmpfs", str(path)], capture_output=True
    )
    return done.returncode == 0


@pytest.fixture(params=["under_a_file", "read_only_mount", "full_mount"])
def unwritable_cache(request, tmp_path):
    """A cache folder that cannot take files, each way a machine can refuse them."""
    import subprocess

    if request.param == "under_a_file":
        (tmp_path / "file").write_text("not a folder")
        yield tmp_path / "file" / "cache"
        return
    folder = tmp_path / request.param
    options = "ro,size=1m" if request.param == "read_only_mount" else "size=8k"
    if not _mount_tmpfs(folder, options):
        pytest.skip("mounting a tmpfs needs root")
    try:
        if request.param == "full_mount":  # room for the probe, not for a result file
            (folder / "filler").write_bytes(b"\0" * 4096)
        yield folder
    finally:
        subprocess.run(["umount", str(folder)], check=True)


def test_an_unwritable_cache_is_reported_and_results_are_kept_in_memory(
    params, unwritable_cache, tmp_path
):
    predictor = Predictor(params, SMALL, cache_dir=unwritable_cache)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        predictor.prepare(jobs=2)  # both speeds computed in worker processes
    assert predictor.ready
    assert "cannot be written" in predictor.cache_problem
    said = [w for w in caught if issubclass(w.category, CacheWarning)]
    assert len(said) == 1 and "kept in memory only" in str(said[0].message)  # said once
    reference = Predictor(params, SMALL, cache_dir=tmp_path / "writable").prepare()
    _same(predictor.query(110 / 3.6, 6), reference.query(110 / 3.6, 6))


# a nearly full folder still takes the small probe file: found when a result is written
@pytest.mark.parametrize("unwritable_cache", ["under_a_file", "read_only_mount"], indirect=True)
def test_an_unwritable_cache_is_found_before_any_work(params, unwritable_cache):
    predictor = Predictor(params, SMALL, cache_dir=unwritable_cache)
    assert "cannot be written" in predictor.check_cache()


def test_the_speeds_the_focus_needs_are_computed_first(params, tmp_path):
    # a 10-speed grid; the focus at 172 km/h needs 160, 170, 180, 190 (cubic weights)
    speeds = tuple(float(v) for v in range(100, 200, 10))
    config = PredictorConfig(**{**SMALL.__dict__, "speeds_kmh": speeds})
    predictor = Predictor(params, config, cache_dir=tmp_path)
    predictor.focus(172 / 3.6)
    order = []

    def stop_after_four(done, total):
        order.append(sorted(set(config.speeds_kmh) - set(predictor.missing_speeds_kmh())))
        if done == 4:
            raise KeyboardInterrupt  # the user stops it: only four speeds computed

    with pytest.raises(KeyboardInterrupt):
        predictor.prepare(jobs=1, progress=stop_after_four)
    assert order[-1] == [160.0, 170.0, 180.0, 190.0]
    assert predictor.ready_for(172 / 3.6) and not predictor.ready
    assert predictor.query(172 / 3.6, 6).std("body_acc") > 0  # answered before the grid


def test_a_cancel_from_another_thread_ends_the_workers_and_keeps_what_was_finished(
    params, tmp_path
):
    import threading

    config = PredictorConfig(**{**SMALL.__dict__, "speeds_kmh": tuple(range(100, 200, 10))})
    predictor = Predictor(params, config, cache_dir=tmp_path)
    first_done, cancelled = threading.Event(), threading.Event()

    def hold_after_the_first(done, total):  # the prepare waits here until the cancel came
        first_done.set()
        cancelled.wait(timeout=60)

    run = threading.Thread(
        target=predictor.prepare, kwargs={"jobs": 2, "progress": hold_after_the_first}
    )
    run.start()
    assert first_done.wait(timeout=120)  # a guard against a hang, not a timing
    predictor.cancel()
    cancelled.set()
    run.join(timeout=60)
    assert not run.is_alive()
    assert multiprocessing.active_children() == []  # the workers are gone
    missing = predictor.missing_speeds_kmh()
    assert 1 <= len(config.speeds_kmh) - len(missing) <= 2  # the first results, cached
    assert not predictor.ready


def test_a_sessions_background_precompute_has_ended_when_cancel_returns(params, tmp_path):
    # the node's shutdown: the workers gone and their pool shut down before the process
    # exits (whenever the cancel comes: before the pool exists, or while it runs)
    from ridepsd.online.config import MonitorConfig
    from ridepsd.online.session import MonitorSession

    # 40 speeds: seconds of work, where the cancel comes at once
    config = PredictorConfig(**{**SMALL.__dict__, "speeds_kmh": tuple(range(100, 300, 5))})
    session = MonitorSession(
        MonitorConfig.from_values({}), Predictor(params, config, cache_dir=tmp_path)
    )
    session.start_prepare(jobs=2)
    session.cancel()
    assert not session._prepare_thread.is_alive()
    assert multiprocessing.active_children() == []
    assert not session.prepared  # stopped, not "ready"


def test_without_a_focus_speeds_are_computed_in_grid_order(params, tmp_path):
    config = PredictorConfig(**{**SMALL.__dict__, "speeds_kmh": (100.0, 110.0, 120.0, 130.0)})
    predictor = Predictor(params, config, cache_dir=tmp_path)
    order = []
    predictor.prepare(
        jobs=1,
        progress=lambda done, total: order.append(
            sorted(set(config.speeds_kmh) - set(predictor.missing_speeds_kmh()))
        ),
    )
    assert order == [[100.0], [100.0, 110.0], [100.0, 110.0, 120.0], list(config.speeds_kmh)]


def test_memory_stays_bounded_over_many_speeds_and_classes(fresh):
    # every spectrum at many speeds (14 x 5 pieces): the pieces kept are capped at 6 x 5
    from ridepsd.model.spectra import spectrum_names
    from ridepsd.online.predictor import SPECTRUM_CACHE_SPECTRA

    cap = SPECTRUM_CACHE_SPECTRA * len(CONFIG.speeds_kmh)
    reference = fresh.query(101.0 / 3.6, 6)
    assert len(spectrum_names()) * len(CONFIG.speeds_kmh) > cap
    for name in spectrum_names():
        for kmh in np.linspace(90.0, 110.0, 21):
            fresh.query(kmh / 3.6, name)
    assert len(fresh._spectrum_cache) == cap
    _same(reference, fresh.query(101.0 / 3.6, 6))  # recomputed pieces, the same numbers
