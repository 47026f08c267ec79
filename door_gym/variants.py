"""``door_gym/AnyVariant-v1``: one of the issue-12 task variants drawn per episode.

The variants are the registered handle and wall ids (``door_gym.registration.HANDLE_IDS`` and
``WALL_IDS``): lever and knob room doors, the knob cabinet door, the room and sliding door in a
wall, the room door at the end of a hallway. Each reset draws one (uniformly, from
``env.np_random``, so seeded resets are reproducible), configures the env as that id does and builds
its scene; ``info["variant"]`` names it. Everything else is :class:`door_gym.env.DoorEnv`.
"""

from __future__ import annotations

from typing import Any

from door_gym.config import EnvConfig
from door_gym.env import DoorEnv
from door_gym.registration import HANDLE_IDS, VERSION, WALL_STEMS


def variant_overrides(version: str = VERSION) -> dict[str, dict[str, Any]]:
    """Variant id (of ``version``) -> the ``EnvConfig`` overrides that make it (family included)."""
    out = {f"door_gym/{stem}-{version}": {"family": family, "handle_type": handle}
           for stem, (family, handle, _) in HANDLE_IDS.items()}
    out.update({f"door_gym/{stem}-{version}": {"family": family, **kwargs}
                for stem, (family, _, kwargs) in WALL_STEMS.items()})
    return out


class AnyVariantDoorEnv(DoorEnv):
    """A :class:`DoorEnv` that draws one of :func:`variant_overrides`'s variants per episode.

    Args: as :class:`DoorEnv`; ``variants`` (optional) restricts the draw to some of the ids;
    ``overrides`` apply to every variant (on top of its own); ``variant_version`` names the variants'
    ids (the v1 registration keeps v1's names)."""

    def __init__(self, config: EnvConfig | None = None, variants: tuple[str, ...] | None = None,
                 render_mode: str | None = None, width: int = 640, height: int = 480,
                 family: str | None = None, variant_version: str = VERSION, **overrides: Any) -> None:
        table = variant_overrides(variant_version)
        names = tuple(variants) if variants is not None else tuple(table)
        bad = [v for v in names if v not in table]
        if bad or not names:
            raise ValueError(f"variants must be a non-empty subset of {sorted(table)}, got {variants}")
        base = config if config is not None else EnvConfig()
        self._variant_names = names
        self._variant_configs = tuple(base.with_overrides(**{**table[v], **overrides}) for v in names)
        super().__init__(config=self._variant_configs[0], render_mode=render_mode, width=width, height=height)
        self.variant: str | None = None

    def _build_scene(self, options: dict[str, Any]):
        k = int(self.np_random.integers(len(self._variant_names)))
        self.variant = self._variant_names[k]
        self.config = cfg = self._variant_configs[k]
        self._families = (cfg.family,)
        return super()._build_scene(options)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        obs, info = super().reset(seed=seed, options=options)
        info["variant"] = self.variant
        return obs, info
