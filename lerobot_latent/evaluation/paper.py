"""Values reported in Losey et al. (ICRA 2020) §V, as `task → model → metric → (mean, sd)`.

Percentages are converted to fractions; `None` marks an SD the paper does not give. The Rotate R² values
are printed in the paper as "0.995 ± 0.004 for cVAE and 0.996 ± 0.002 for cVAE"; we read the first as cAE.
"""

from __future__ import annotations

PAPER: dict[str, dict[str, dict[str, tuple[float, float | None]]]] = {
    "planar_sine": {
        "pca": {"recon_rel_pca": (1.0, None), "control_rel_pca": (1.0, None), "r2": (0.99, None)},
        "ae": {"recon_rel_pca": (0.980, 0.006), "control_rel_pca": (1.04, None)},
        "vae": {"recon_rel_pca": (1.00, 0.008), "control_rel_pca": (1.06, None)},
        "cae": {"recon_rel_pca": (0.0137, 0.012), "control_rel_pca": (0.056, None), "r2": (0.94, 0.04)},
        "cvae": {"recon_rel_pca": (0.0374, 0.004), "control_rel_pca": (0.111, None), "r2": (0.95, 0.01)},
    },
    "planar_rotate": {
        "pca": {"recon_rel_pca": (1.0, None), "control_rel_pca": (1.0, None)},
        "ae": {"recon_rel_pca": (0.287, 0.048), "control_rel_pca": (0.568, 0.09)},
        "vae": {"recon_rel_pca": (0.380, 0.058), "control_rel_pca": (0.715, 0.08)},
        "cae": {"recon_rel_pca": (0.0065, 0.0005), "control_rel_pca": (0.054, 0.001), "r2": (0.995, 0.004)},
        "cvae": {"recon_rel_pca": (0.0084, 0.0007), "control_rel_pca": (0.059, 0.001), "r2": (0.996, 0.002)},
    },
    "planar_circle": {
        "ae": {"latent_angle_deg": (27.0, 20.0)},
        "vae": {"latent_angle_deg": (34.0, 15.0)},
        "cae": {"latent_angle_deg": (72.0, 9.0)},
        "cvae": {"latent_angle_deg": (74.0, 12.0)},
    },
    "planar_reach": {
        "vae": {"reach_final_dist": (0.57, 0.38), "reach_path_length": (5.1, 2.8)},
        "cvae": {"reach_final_dist": (0.48, 0.5), "reach_path_length": (3.1, 0.5)},
    },
}
