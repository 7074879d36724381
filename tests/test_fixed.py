"""The fixed-vehicle model: the paper's section 6.2 numbers and independent references."""

import numpy as np
import pytest
import scipy.sparse
import scipy.sparse.linalg

from ridepsd.model.geometry import wheel_positions
from ridepsd.model.spectra import spectrum_by_name
from ridepsd.model.track import chain_matrices, hermite_shape_functions
from ridepsd.model.vehicle import WHEEL_DOFS, vehicle_matrices
from ridepsd.solvers.fixed import fixed_transfer_functions, predict_fixed

SPEED = 100 / 3.6
FRA6 = spectrum_by_name("fra6")


@pytest.fixture(scope="module")
def paper_result(params):
    return predict_fixed(params, SPEED, FRA6, m=20)


def _peak(params, channel, lo_hz, hi_hz):
    """Largest PSD value on a dense grid of the band (the paper reads peaks off curves)."""
    f = np.linspace(lo_hz, hi_hz, 4001)
    psd = np.abs(fixed_transfer_functions(params, SPEED, f, m=20)[channel]) ** 2
    psd *= FRA6.temporal_psd_per_hz(f, SPEED)
    return f[np.argmax(psd)], psd.max()


def test_peak_a_body_acceleration_matches_the_paper(params):
    _, value = _peak(params, "body_acc", 0.5, 10.0)
    assert value == pytest.approx(1.614036e-2, rel=0.01)


def test_peak_b_first_wheel_force_matches_the_paper(params):
    f, value = _peak(params, "wheel1_force", 20.0, 200.0)
    assert value == pytest.approx(4.055e7, rel=0.01)
    assert 45.0 < f < 58.0  # the P2 wheel-on-track resonance


def test_peak_c_second_wheel_force_matches_the_paper(params):
    _, value = _peak(params, "wheel2_force", 20.0, 200.0)
    assert value == pytest.approx(3.1681e7, rel=0.05)


def test_peak_d_sleeper_acceleration_matches_the_paper(params):
    _, value = _peak(params, "sleeper1_acc", 48.0, 55.0)
    assert value == pytest.approx(39.5725, rel=0.01)


def test_body_bogie_and_sleeper_stds_match_table_4(paper_result):
    assert paper_result.std("body_acc") == pytest.approx(0.1126, rel=0.01)
    assert paper_result.std("bogie1_acc") == pytest.approx(0.4388, rel=0.02)
    assert paper_result.std("sleeper1_acc") == pytest.approx(38.738, rel=0.03)


def test_wheel_force_std_is_about_21_kn_not_table_4s_26_kn(paper_result):
    # two independent computations of this model give 20.5-21.3 kN (docs/design.md); the
    # paper's 26 189 N is not reproduced and nothing is tuned to reach it
    assert 20.0e3 < paper_result.std("wheel1_force") < 22.0e3


def _direct_fixed_model(params, f_hz, n_cells=300):
    """Vehicle + a long open FE track + contact springs, assembled and solved directly.

    Shares only the element matrices with ridepsd's fixed model: no Floquet basis, no
    receptances, no influence range; the rail couples all four wheels.
    """
    vehicle = vehicle_matrices(params.vehicle)
    mass, damping, stiffness = chain_matrices(params.track, n_cells, periodic=False)
    n_v, n_t = 10, mass.shape[0]
    w = 2 * np.pi * f_hz
    z_track = (stiffness - w**2 * mass + 1j * w * damping).tolil()
    z = scipy.sparse.lil_matrix((n_v + n_t, n_v + n_t), dtype=complex)
    z[:n_v, :n_v] = vehicle.stiffness - w**2 * vehicle.mass + 1j * w * vehicle.damping
    z[n_v:, n_v:] = z_track
    wheels = wheel_positions(params)
    origin = n_cells // 2 + 10  # wheel 1 sits on node `origin`, the others behind it
    k_h = params.contact_stiffness_n_per_m
    contacts, load = [], np.zeros(n_v + n_t, dtype=complex)
    lags = wheels.time_lags_s(SPEED)
    for i in range(4):
        node = origin + wheels.bay[i]
        a = np.zeros(n_v + n_t)
        a[n_v + np.array([4 * node, 4 * node + 1, 4 * node + 4, 4 * node + 5])] = (
            hermite_shape_functions(wheels.zeta[i], params.track.sleeper_spacing_m)
        )
        a[WHEEL_DOFS[i]] = -1.0
        r = np.exp(-1j * w * lags[i])
        # contact energy k_h/2 (w_rail + r - z_wheel)^2
        z += k_h * scipy.sparse.lil_matrix(np.outer(a, a))
        load -= k_h * a * r
        contacts.append((a, r))
    u = scipy.sparse.linalg.spsolve(z.tocsc(), load)
    forces = np.array([k_h * (a @ u + r) for a, r in contacts])
    return {
        "body_acc": -(w**2) * u[0],
        # the body above the leading pivot: bounce + x pitch, x = +l_c (fig. 1)
        "body_front_acc": -(w**2) * (u[0] + 0.5 * params.vehicle.bogie_spacing_m * u[1]),
        "bogie1_acc": -(w**2) * u[2],
        # the leading bogie's frame above wheelset 1: bounce + l_t pitch (fig. 1)
        "bogie1_front_acc": -(w**2) * (u[2] + 0.5 * params.vehicle.wheelset_spacing_m * u[3]),
        "wheel3_acc": -(w**2) * u[WHEEL_DOFS[2]],
        "wheel1_force": forces[0],
        "wheel2_force": forces[1],
        "wheel4_force": forces[3],
        "sleeper1_acc": -(w**2) * u[n_v + 4 * origin + 2],
        "ballast1_acc": -(w**2) * u[n_v + 4 * origin + 3],
    }


@pytest.mark.parametrize("f_hz", (1.0, 5.0, 51.0, 90.0))
def test_fixed_model_equals_a_directly_assembled_vehicle_on_a_long_track(params, f_hz):
    direct = _direct_fixed_model(params, f_hz)
    ours = fixed_transfer_functions(params, SPEED, np.array([f_hz]), m=100)
    for name, value in direct.items():
        # below ~100 Hz track waves decay by > 1e-8 over the 33 bays between bogies and
        # over the 50 m to the track ends, so the influence range and the ring images
        # cost < 1e-6
        assert ours[name][0] == pytest.approx(value, rel=1e-6), name


def test_rigid_track_and_rigid_contact_make_the_wheel_follow_the_profile(params):
    rigid = params.replace(
        track__railpad_stiffness_n_per_m=1e15,
        track__ballast_stiffness_n_per_m=1e15,
        track__subgrade_stiffness_n_per_m=1e15,
        track__rail_bending_stiffness_nm2=1e15,
        contact__hertz_constant_m_per_n23=1e-16,
    )
    f = np.array([0.7, 3.0, 20.0])
    w = 2 * np.pi * f
    h = fixed_transfer_functions(rigid, SPEED, f, m=20)
    # wheel 1 displacement = r(t): acceleration -w^2 per metre of irregularity; the
    # residual compliance (1e-15 m/N against a 1e4 N/m-scale wheel load) is negligible
    np.testing.assert_allclose(h["wheel1_acc"], -(w**2), rtol=1e-5)


def test_result_carries_grid_units_and_json(paper_result, tmp_path):
    data = paper_result.to_dict()
    assert data["frequencies_hz"][0] == pytest.approx(0.5)
    assert data["frequencies_hz"][-1] == pytest.approx(2000.0)
    assert data["channels"]["wheel1_force"]["unit"] == "N"
    assert len(data["channels"]["body_acc"]["psd"]) == len(data["frequencies_hz"])
    # the std is the root of the integral of the returned PSD over the returned grid
    f = np.array(data["frequencies_hz"])
    psd = np.array(data["channels"]["sleeper1_acc"]["psd"])
    assert np.sqrt(np.trapezoid(psd, f)) == pytest.approx(data["channels"]["sleeper1_acc"]["std"])


def test_bad_inputs_are_refused(params):
    with pytest.raises(ValueError, match="speed_mps"):
        fixed_transfer_functions(params, -1.0, np.array([1.0]))
    with pytest.raises(ValueError, match="positive"):
        fixed_transfer_functions(params, SPEED, np.array([0.0, 1.0]))
