"""Surface physics: where modes live, how deep they reach, which are topological.

Every name below is imported from its module on first use (PEP 562): ``slabmodes slab`` needs
the classification and its Green's function, not the nodal-ring search, the thickness choice,
the iso-frequency maps or the sheets (about a third of this package's import time).
"""
from __future__ import annotations

from .._namespace import lazy_attribute, lazy_dir

#: Public name -> the module of this package that defines it.
_EXPORTS = {
    **dict.fromkeys(("layer_energy", "surface_weights", "decay_lengths", "Localization", "localization_metrics"),
                    "localization"),
    **dict.fromkeys(("degenerate_clusters", "separate_surfaces"), "cluster"),
    **dict.fromkeys(("SECTORS", "MirrorLine", "mirror_line", "mode_parity", "mode_sectors"), "sectors"),
    **dict.fromkeys(("KZ_PERIOD_PI_OVER_A", "ProjectedGap", "ProjectedBands", "projected_bands",
                     "projected_band_ranges", "gap_of", "sector_projected_bands"), "projected"),
    **dict.fromkeys(("ZAK_ORIGINS", "ZakPhases", "zak_phases", "zak_phase"), "zak"),
    **dict.fromkeys(("SIDES", "SurfaceBlocks", "surface_blocks", "surface_green", "spectral_function",
                     "surface_state_frequencies", "surface_state_sectors", "evanescent_decay_lengths"), "greens"),
    **dict.fromkeys(("MODE_CLASSES", "BINDINGS", "Thresholds", "Classification", "BulkEvidence", "bulk_evidence",
                     "classify_modes", "surface_states_by_termination"), "classify"),
    **dict.fromkeys(("ThicknessChoice", "choose_thickness"), "thickness"),
    **dict.fromkeys(("IsoFrequencyMap", "spectral_map", "slab_map", "projected_rings"), "isofrequency"),
    **dict.fromkeys(("SHEET_PAIRS", "SheetStructure", "sheet_structure", "sheet_frequency_hz", "sheet_functions",
                     "sheet_pairs"), "sheets"),
    **dict.fromkeys(("MIRROR_PLANES", "NodalRing", "ChainPoint", "NodalReport", "find_nodal_rings",
                     "ring_berry_phases"), "nodal"),
}

__all__ = list(_EXPORTS)


def __getattr__(name: str):
    return lazy_attribute(__name__, __path__, _EXPORTS, globals(), name)


def __dir__():
    return lazy_dir(globals(), __all__)
