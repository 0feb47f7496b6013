"""libLLVM detection, and registration of the integrators for every JIT variant."""
import glob
import os
import subprocess
import sys

import pytest

from lightcuts_mi import _llvm


def test_old_llvm_version_is_refused_with_instructions():
    with pytest.raises(_llvm.LLVMVersionError) as e:
        _llvm.check_version((15, 0, 6))
    msg = str(e.value)
    assert "15.0.6" in msg and "libllvm19" in msg and "DRJIT_LIBLLVM_PATH" in msg


def test_new_llvm_version_and_missing_backend_pass():
    _llvm.check_version((19, 1, 7))
    _llvm.check_version((17, 0, 0))
    _llvm.check_version(None)  # backend not initialised: nothing to check


def test_find_libllvm_returns_a_new_enough_library():
    path = _llvm.find_libllvm()
    if path is None:
        pytest.skip("no libLLVM >= 17 installed on this machine")
    assert os.path.isfile(path) and _llvm.major_from_name(path) >= _llvm.MIN_LLVM_MAJOR


def _run(code, env_extra=None):
    env = {k: v for k, v in os.environ.items() if k != "DRJIT_LIBLLVM_PATH"}
    env.update(env_extra or {})
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          env=env, timeout=300)


# Dr.Jit itself refuses LLVM < 15; 15 and 16 load and then abort on llvm.maximum
OLD = sorted(p for p in glob.glob("/usr/lib/*/libLLVM-1[56].so*") + glob.glob("/usr/lib/*/libLLVM.so.1[56]*")
             if os.path.isfile(p))


@pytest.mark.skipif(not OLD, reason="no libLLVM < 17 installed to test against")
def test_import_under_old_llvm_raises_instead_of_aborting():
    code = ("import mitsuba as mi; mi.set_variant('llvm_ad_rgb')\n"
            "try:\n    import lightcuts_mi\nexcept ImportError as e:\n"
            "    print('REFUSED', e); raise SystemExit(3)\n")
    r = _run(code, {"DRJIT_LIBLLVM_PATH": OLD[0]})
    assert r.returncode == 3, (r.returncode, r.stderr[-2000:])  # not SIGABRT (-6)
    assert "REFUSED" in r.stdout and "libllvm19" in r.stdout


def test_import_first_picks_a_working_llvm():
    if _llvm.find_libllvm() is None:
        pytest.skip("no libLLVM >= 17 installed")
    code = ("import os, lightcuts_mi, drjit as dr, mitsuba as mi\n"
            "print(os.environ.get('DRJIT_LIBLLVM_PATH')); mi.set_variant('llvm_ad_rgb')\n"
            "print(dr.detail.llvm_version()[0]); print(dr.maximum(mi.Float(1, 3), 2.0))\n")
    r = _run(code)
    assert r.returncode == 0, r.stderr[-2000:]
    lines = r.stdout.split("\n")
    assert lines[0] == _llvm.find_libllvm() and int(lines[1]) >= 17


def test_registration_when_variant_is_set_after_import():
    code = ("import lightcuts_mi, mitsuba as mi\n"
            "mi.set_variant('llvm_ad_rgb')\n"
            "for t in ('vpl', 'lightcuts'):\n"
            "    print(type(mi.load_dict({'type': t})).__name__)\n"
            "mi.set_variant('llvm_ad_mono'); mi.set_variant('llvm_ad_rgb')\n"
            "print(isinstance(mi.load_dict({'type': 'vpl'}), mi.SamplingIntegrator))\n")
    r = _run(code)
    assert r.returncode == 0, r.stderr[-2000:]
    assert r.stdout.split() == ["VPLIntegrator", "LightcutsIntegrator", "True"]


def _load_error(setup: str, plugin: str, after: str = "") -> str:
    """Stdout of a fresh process that runs ``setup``, loads ``plugin`` and prints
    ``ERR <message>`` for the error that raises, then runs ``after``."""
    code = (setup + "\ntry:\n    mi.load_dict({'type': %r})\nexcept Exception as e:\n"
            "    print('ERR', e)\n" % plugin + after)
    r = _run(code)
    assert r.returncode == 0, r.stderr[-2000:]
    return r.stdout


def test_scalar_variant_gets_a_clear_error():
    out = _load_error("import mitsuba as mi; mi.set_variant('scalar_rgb'); import lightcuts_mi",
                      "lightcuts")
    assert "ERR" in out and "JIT variant" in out and "llvm_ad_rgb" in out


def test_mono_variant_gets_a_clear_error():
    """Non-RGB JIT variants are refused when an integrator is made, not deep in a kernel."""
    out = _load_error("import lightcuts_mi, mitsuba as mi; mi.set_variant('llvm_ad_mono')", "vpl",
                      "mi.set_variant('llvm_ad_rgb')\n"
                      "print(isinstance(mi.load_dict({'type': 'lightcuts'}), mi.SamplingIntegrator))\n")
    assert "ERR" in out and "RGB JIT variant" in out and "llvm_ad_mono" in out
    assert out.split()[-1] == "True"
