"""Surface physics: where modes live, how deep they reach, which are topological."""
from .localization import layer_energy, surface_weights, decay_lengths, Localization, localization_metrics
from .cluster import degenerate_clusters, separate_surfaces
from .sectors import SECTORS, MirrorLine, mirror_line, mode_parity, mode_sectors
from .projected import (KZ_PERIOD_PI_OVER_A, ProjectedGap, ProjectedBands, projected_bands, projected_band_ranges,
                        gap_of, sector_projected_bands)
from .zak import ZAK_ORIGINS, ZakPhases, zak_phases, zak_phase
from .greens import (SIDES, SurfaceBlocks, surface_blocks, surface_green, spectral_function, surface_state_frequencies,
                     surface_state_sectors, evanescent_decay_lengths)
from .classify import (MODE_CLASSES, BINDINGS, Thresholds, Classification, BulkEvidence, bulk_evidence, classify_modes,
                       surface_states_by_termination)
from .thickness import ThicknessChoice, choose_thickness
from .isofrequency import IsoFrequencyMap, spectral_map, slab_map, projected_rings
from .sheets import SHEET_PAIRS, SheetStructure, sheet_structure, sheet_frequency_hz, sheet_functions, sheet_pairs
from .nodal import MIRROR_PLANES, NodalRing, ChainPoint, NodalReport, find_nodal_rings, ring_berry_phases

__all__ = ["layer_energy", "surface_weights", "decay_lengths", "Localization", "localization_metrics",
           "degenerate_clusters", "separate_surfaces",
           "SECTORS", "MirrorLine", "mirror_line", "mode_parity", "mode_sectors",
           "KZ_PERIOD_PI_OVER_A", "ProjectedGap", "ProjectedBands", "projected_bands", "projected_band_ranges", "gap_of",
           "sector_projected_bands",
           "ZAK_ORIGINS", "ZakPhases", "zak_phases", "zak_phase",
           "SIDES", "SurfaceBlocks", "surface_blocks", "surface_green", "spectral_function",
           "surface_state_frequencies", "surface_state_sectors", "evanescent_decay_lengths",
           "MODE_CLASSES", "BINDINGS", "Thresholds", "Classification", "BulkEvidence", "bulk_evidence", "classify_modes",
           "surface_states_by_termination",
           "ThicknessChoice", "choose_thickness",
           "IsoFrequencyMap", "spectral_map", "slab_map", "projected_rings",
           "SHEET_PAIRS", "SheetStructure", "sheet_structure", "sheet_frequency_hz", "sheet_functions", "sheet_pairs",
           "MIRROR_PLANES", "NodalRing", "ChainPoint", "NodalReport", "find_nodal_rings", "ring_berry_phases"]
