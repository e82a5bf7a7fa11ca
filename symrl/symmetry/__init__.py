"""Symmetry specs and operators: the contract between the trainer and the verifier."""

from symrl.symmetry.operators import (
    Operators,
    build_operators,
    left_to_right,
    merge_action,
    merge_parts,
    mirror_act,
    mirror_obs,
    right_to_left,
    split_action,
    swap_onehot,
    transform_act,
    transform_obs,
)
from symrl.symmetry.spec import (
    Generator,
    Joint,
    ObsBlock,
    Spec,
    SpecError,
    SpecWarning,
    load_spec,
    resolve_spec_path,
    robot_file,
    spec_files,
    spec_hash,
    standalone_text,
    tasks_dir,
)

__all__ = [
    "Generator", "Joint", "ObsBlock", "Operators", "Spec", "SpecError", "SpecWarning", "build_operators",
    "left_to_right", "load_spec", "merge_action", "merge_parts", "mirror_act", "mirror_obs", "resolve_spec_path",
    "right_to_left", "robot_file", "spec_files", "spec_hash", "split_action", "standalone_text", "swap_onehot",
    "tasks_dir", "transform_act", "transform_obs",
]
