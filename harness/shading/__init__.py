"""The seed's illumination model in float64 NumPy: the oracle both backends are tested against."""

from harness.shading.oracle import ShadingTerms, half_vector_power, light_at, shade, shade_pixels, specular_power

__all__ = ["ShadingTerms", "light_at", "shade", "shade_pixels", "specular_power", "half_vector_power"]
