"""In CI the machine has everything the suite needs: nothing may be skipped for lack of libLLVM or a browser."""

from __future__ import annotations

from environment_support import require_browser, require_llvm


def test_dr_jit_llvm_variants_are_usable():
    require_llvm()
    from harness.mitsuba.variant import select_variant

    assert select_variant("auto").startswith(("llvm_ad", "cuda_ad"))


def test_headless_browser_is_installed():
    require_browser()


def test_strict_mode_turns_a_missing_requirement_into_a_failure(monkeypatch):
    """The switch itself: with CI=true the helper fails where it would skip (checked on a fake requirement)."""
    import _pytest.outcomes
    import environment_support

    monkeypatch.setattr(environment_support, "STRICT", True)
    try:
        environment_support.require("a fake requirement")
    except _pytest.outcomes.Failed as failure:
        assert "a fake requirement" in str(failure)
    else:
        raise AssertionError("require() did not fail in strict mode")
