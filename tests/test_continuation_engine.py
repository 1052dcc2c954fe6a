"""The one continuation engine behind both balances: the multi-harmonic branch marks its slip
corners like the single-harmonic one, whose kinks are located exactly on U = d."""

import pytest
import qzsfric as qf

KINDS = ("fold_jump_down", "fold_jump_up", "slip_onset", "slip_end")


@pytest.mark.parametrize(
    ("zhat", "slip_force", "kink_fold"),
    [(0.035, 10.0, True), (0.045, 10.0, True), (0.055, 10.0, False), (0.065, 2.0, True)],
)
def test_mhb_slip_corners_match_closed_form_kinks(zhat, slip_force, kink_fold):
    """AFT at H = 1 against the closed-form branch: the same folds and slip points with the same
    smoothness, at the same Omega to the AFT sampling error (default 256 samples: measured
    <= 6.3e-7, asserted 1e-5). The jump-down fold is non-smooth (on the slip end) at Zhat 0.035
    and 0.045, smooth just before the slip end at 0.055."""
    iso = qf.Isolator.paper().replace(slip_force=slip_force)
    wn = iso.omega_n
    window = (0.02 * wn, 0.4 * wn)
    hb = qf.frf(iso, zhat * iso.a, omega=window)
    aft = qf.frf(iso, zhat * iso.a, omega=window, harmonics=1, aft=True)

    def pts(r):
        return sorted((s.kind, s.smooth, s.Omega) for s in r.special if s.kind in KINDS)

    a, b = pts(hb), pts(aft)
    assert [x[:2] for x in a] == [x[:2] for x in b]
    for x, y in zip(a, b, strict=True):
        assert abs(x[2] - y[2]) < 1e-5, (x, y)
    (fold,) = [s for s in aft.special if s.kind == "fold_jump_down"]
    assert fold.smooth is not kink_fold
    if kink_fold:
        (end,) = [s for s in aft.special if s.kind == "slip_end"]
        assert fold.omega == end.omega
