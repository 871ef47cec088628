"""Collection that makes wood tools where the game allows it, so the world model sees crafts (Crafter; beyond the paper).

The shipped agent makes a wood sword in 5% of its episodes and a wood pickaxe in 2% (80 000 frames of its play,
`benchmarks/session29/craft_probe.sh`): the 50 000-frame store its world model trained on holds 12 swords and 11
pickaxes. With the real frames as input that world model's unlock head gives a held-out real sword 0.02 and a
pickaxe 0.05 (`results/head_diagnostics_session29_craft.json`), so the dream almost never pays a tool and an agent
trained there cannot learn to make one. `ToolCrafts` wraps the collecting policy: when a table stands in the 3x3
tiles around the player and it holds wood (`info["table_nearby"]`, `info["inventory"]` of
`deltasim.envs.crafter.CrafterEnv`, privileged state the agent never reads), with probability `prob` per step it
makes a wood tool: the pickaxe if it has none, else the sword if it has none, else either at random. Otherwise,
with the same probability, it gathers what a tool needs: facing a tree (`info["facing_material"]`) with less wood
than a table and two tools cost, it chops (`do`); with no table near and wood for a table and a tool, it places a
table (the game puts it on the tile the player faces if that is grass, sand or path). The agent alone rarely holds
more than one wood (4 000 frames of its play with crafting only where it already could: one tool made).
"""

from __future__ import annotations

import crafter
import numpy as np

from deltasim.data.policies import Policy, observe_infos, reset_policy
from deltasim.envs.crafter import ACTION_NAMES

MAKE_PICKAXE = ACTION_NAMES.index("make_wood_pickaxe")
MAKE_SWORD = ACTION_NAMES.index("make_wood_sword")
PLACE_TABLE = ACTION_NAMES.index("place_table")
DO = ACTION_NAMES.index("do")
TABLE_WOOD = int(crafter.constants.place["table"]["uses"]["wood"])
"""Wood a table costs (a wood tool costs one)."""


def _seen(infos: dict, key: str, n: int) -> np.ndarray:
    """(N,) bool: the envs whose `infos[key]` a vector env filled in (its `_key` mask; all of them without one)."""
    return np.broadcast_to(np.asarray(infos.get(f"_{key}", True), dtype=bool), (n,))


class ToolCrafts:
    """Follow `policy`, but make a wood tool with probability `prob` at each step where the game would allow it (and
    gather wood at a tree and place a table first where none is near)."""

    def __init__(self, policy: Policy, prob: float, seed: int | None = None) -> None:
        if not 0.0 <= prob <= 1.0:
            raise ValueError(f"ToolCrafts: prob must be in [0, 1], got {prob}")
        self.policy, self.prob = policy, float(prob)
        self.rng = np.random.default_rng(seed)
        self.able: np.ndarray | None = None  # (N,) bool: a table nearby and wood in hand
        self.can_place: np.ndarray | None = None  # (N,) bool: no table nearby, wood for a table and a tool
        self.can_chop: np.ndarray | None = None  # (N,) bool: facing a tree, wood short of a table and 2 tools
        self.tools: np.ndarray | None = None  # (N, 2) int: wood pickaxes, wood swords held
        self.crafts = 0
        """Tool-making actions issued so far."""
        self.tables = 0
        """Table-placing actions issued so far."""
        self.chops = 0
        """Tree-chopping actions issued so far."""

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        """The wrapped policy's actions, replaced by a craft, a chop or a table in the envs that draw one now."""
        n = len(obs)
        actions = np.asarray(self.policy(obs), dtype=np.int64).copy()  # (N,) the policy sees every frame
        if self.able is None or self.able.shape != (n,):
            return actions
        draw = self.rng.random(n) < self.prob  # (N,)
        craft = self.able & draw
        chop = self.can_chop & draw & ~craft
        place = self.can_place & draw & ~chop
        either = np.where(self.rng.random(n) < 0.5, MAKE_PICKAXE, MAKE_SWORD)
        choice = np.where(self.tools[:, 0] == 0, MAKE_PICKAXE, np.where(self.tools[:, 1] == 0, MAKE_SWORD, either))
        actions[craft] = choice[craft]
        actions[chop], actions[place] = DO, PLACE_TABLE
        self.crafts += int(craft.sum())
        self.tables += int(place.sum())
        self.chops += int(chop.sum())
        return actions

    def reset(self, env_indices: np.ndarray) -> None:
        """Forward to the wrapped policy's reset hook (the next info says what a new episode holds)."""
        reset_policy(self.policy, env_indices)

    def observe_infos(self, infos: dict) -> None:
        """Read `infos["table_nearby"]` (N,), `infos["inventory"]` (none of the two: no crafts) and
        `infos["facing_material"]` (none: no chops), and forward them."""
        table, inventory = infos.get("table_nearby"), infos.get("inventory")
        if table is None or inventory is None:
            self.able = self.can_place = self.can_chop = self.tools = None
        else:
            n = len(np.atleast_1d(table))
            rows = _inventory_rows(inventory, infos.get("_inventory"), n)  # (N, 3) wood, pickaxes, swords
            seen = _seen(infos, "table_nearby", n)
            table = seen & np.asarray(table, dtype=bool).reshape(n)
            self.able = table & (rows[:, 0] >= 1)
            self.can_place = seen & ~table & (rows[:, 0] >= TABLE_WOOD + 1)
            facing = infos.get("facing_material")
            tree = np.zeros(n, bool) if facing is None else np.array([f == "tree" for f in np.atleast_1d(facing)])
            self.can_chop = seen & tree & (rows[:, 0] < TABLE_WOOD + 2)
            self.tools = rows[:, 1:]
        observe_infos(self.policy, infos)


def _inventory_rows(inventory, mask, n: int) -> np.ndarray:
    """(N, 3) int: wood, wood pickaxes, wood swords per env, from a vector env's `infos["inventory"]` (a dict of
    (N,) arrays, gymnasium's merge of per-env dicts) or a sequence of per-env dicts; rows `mask` leaves out: 0."""
    keys = ("wood", "wood_pickaxe", "wood_sword")
    if isinstance(inventory, dict):
        rows = np.stack([np.broadcast_to(np.asarray(inventory.get(k, 0)), (n,)) for k in keys], axis=1)
    else:
        rows = np.array([[int((inv or {}).get(k, 0)) for k in keys] for inv in inventory])
    keep = np.broadcast_to(np.asarray(True if mask is None else mask, dtype=bool), (n,))
    return np.where(keep[:, None], rows, 0).astype(np.int64)
