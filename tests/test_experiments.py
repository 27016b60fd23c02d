"""The experiments layer: the disk cache and the paper-vs-ours tables."""
import numpy as np
import pytest

from robsat_lib import experiments as ex


def test_cache_returns_the_stored_result_and_recomputes_a_corrupt_file(tmp_path, monkeypatch):
    monkeypatch.setenv("ROBSAT_CACHE", str(tmp_path))
    calls = []

    @ex.cached
    def square(x):
        calls.append(x)
        return np.array([x * x])

    assert square(3)[0] == 9 and square(3)[0] == 9
    assert calls == [3]                       # second call came from disk
    assert square(4)[0] == 16 and calls == [3, 4]
    for f in tmp_path.glob("square-*.pkl"):
        f.write_bytes(b"not a pickle")
    assert square(3)[0] == 9 and calls == [3, 4, 3]
    assert ex.clear_cache() == 2


def test_compare_reports_differences_and_refuses_mismatched_shapes():
    df = ex.compare([1.1, 2.0], [1.0, 2.5])
    np.testing.assert_allclose(df["difference"], [0.1, -0.5])
    np.testing.assert_allclose(df["difference (%)"], [10.0, -20.0])
    with pytest.raises(ValueError, match="shape"):
        ex.compare([1.0], [1.0, 2.0])


def test_uncontrolled_peaks_scale_linearly_with_the_record(tmp_path, monkeypatch):
    monkeypatch.setenv("ROBSAT_CACHE", str(tmp_path))
    a = ex.uncontrolled_peaks("chopra", pga_g=0.112)
    b = ex.uncontrolled_peaks("chopra", pga_g=0.224)
    np.testing.assert_allclose(b["drift_cm"], 2 * a["drift_cm"], rtol=1e-10)
    np.testing.assert_allclose(b["acc"], 2 * a["acc"], rtol=1e-10)
