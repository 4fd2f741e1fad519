"""``make table3``: every row of the paper's Table 3, trained, evaluated and reported.

For each row and seed, two runs (cached under ``runs/table3/``, resumable; every
row's ``full`` run comes first, then the ``heldout`` runs):

(a) ``heldout``: trained on train minus ~10 held-out maps (a fixed, seeded
    choice), early-stopped on dev minus those maps. Scored on that dev
    (seen-map estimate) and on every train and dev example of the held-out maps
    (unseen-map estimate, standing in for test-new).
(b) ``full``: trained on all of train, early-stopped on dev, scored on dev.
    Seed 0's model is saved compactly to ``model_store/table3/<row>/``.

``docs/results.md`` is rewritten after every finished run, so a partial table
is always there; rerunning the same command completes it.
"""

from __future__ import annotations

import json
import os
import random
import shutil
import time
from collections.abc import Callable, Iterable
from dataclasses import replace
from pathlib import Path
from typing import Any

from app.data.dataset import Example, load_split, write_split
from app.experiments.plan import Table3, shown_path
from app.experiments.results import write_results
from app.experiments.rows import ROW_ORDER, ROWS, row
from app.maps.schema import NavMap
from app.translator.config import ConfigError, ModelConfig, TrainConfig
from app.translator.evaluate import evaluate_items
from app.translator.store.files import is_model_folder
from app.translator.store.folder import load_model, save_model
from app.translator.training.averaging import finish_run
from app.translator.training.members import ensemble_card, ensemble_of, load_member
from app.translator.training.train import train_run

__all__ = ["Table3", "carve_heldout", "model_card", "run_table3"]

Data = tuple[list[Example], dict[str, NavMap]]


def heldout_maps(train_maps: Iterable[str], *, count: int = 10, seed: int = 0) -> list[str]:
    """The training maps held out of the held-out-maps runs: ``count`` of them, by ``seed``."""
    return sorted(random.Random(seed).sample(sorted(train_maps), count))


def carve_heldout(data_dir: Path, out_dir: Path, *, count: int = 10, seed: int = 0,
                  maps_dir: Path | None = None) -> tuple[list[str], dict[str, Data]]:
    """Write ``train``/``dev``/``heldout`` splits without/with ``count`` held-out maps
    (on the maps of ``maps_dir``, default the dataset's own)."""
    train, train_maps = load_split(data_dir, "train", maps_dir=maps_dir)
    dev, dev_maps = load_split(data_dir, "dev", maps_dir=maps_dir)
    held = heldout_maps(train_maps, count=count, seed=seed)
    keep = set(held)
    maps = {**dev_maps, **train_maps}
    splits = {
        "train": [e for e in train if e.map_id not in keep],
        "dev": [e for e in dev if e.map_id not in keep],
        "heldout": [e for e in train + dev if e.map_id in keep],
    }
    marker = out_dir / "heldout_maps.json"
    if not marker.exists() or json.loads(marker.read_text("utf-8")) != held:
        # Written aside and renamed into place: two table3 processes may start together.
        tmp = out_dir.with_name(f"{out_dir.name}.tmp-{os.getpid()}")
        shutil.rmtree(tmp, ignore_errors=True)
        for name, examples in splits.items():
            write_split(tmp, name, examples, maps)
        (tmp / marker.name).write_text(json.dumps(held) + "\n", encoding="utf-8")
        shutil.rmtree(out_dir, ignore_errors=True)
        out_dir.parent.mkdir(parents=True, exist_ok=True)
        try:
            tmp.rename(out_dir)
        except OSError:  # the other process got there first with the same splits
            shutil.rmtree(tmp, ignore_errors=True)
    return held, {name: load_split(out_dir, name) for name in splits}


def _word_vectors(embeddings: str | None) -> str:
    if embeddings is None:
        return "- Word vectors: learned from scratch."
    if embeddings == "wordpiece":
        return ("- Word vectors: started from `wordpiece` (the packaged MiniLM word-piece "
                "table, projected to the word dimension), then trained.")
    return (f"- Word vectors: started from the GloVe-format file `{Path(embeddings).name}`, "
            "then trained.")


def model_card(name: str, mc: ModelConfig, metrics: dict[str, Any], *, trained_on: str,
               embeddings: str | None = None, fine: bool = False) -> str:
    """The model card; ``embeddings`` is what training started the word vectors from;
    ``fine``: it was trained on fine-grained maps."""
    origin = ("A row of the paper's Table 3 (Zang et al. 2018), reproduced and trained by "
              "navplan." if mc.decoder == "behavior" else
              "navplan's own translator (a decoder over the current node's outgoing edges), "
              "compared with the rows of the paper's Table 3 (Zang et al. 2018).")
    title = ROWS[name].title if name in ROWS else name
    lines = [f"# {name}: {title}", "", origin, "",
             f"- Data: behavioral-navigation dataset, split `{trained_on}`; early stopping "
             "on dev exact match.",
             f"- Model: graph input {mc.use_graph}, mask {mc.mask}, ordered triplets "
             f"{mc.ordered_triplets}, DFS verification {mc.verify_dfs}; H={mc.hidden}, "
             f"word dim {mc.word_dim}, dropout {mc.dropout}"
             + (f"; cf runs {mc.cf_runs}, map memory {mc.memory_dropout < 1.0}, route "
                f"memory {mc.route_memory}, attention over the edges {mc.edge_attention}."
                if mc.decoder == "edge" else "."),
             _word_vectors(embeddings),
             "- Figures (EM/F1/GM in %, ED mean count):"]
    if avg := metrics.get("averaging"):
        lines.insert(-1, f"- Weights: the mean of epoch {avg['best_epoch']} (the best, dev EM "
                     f"{avg['best_dev_em']:.2f}) and epoch {avg['last_epoch']} (the last), "
                     f"dev EM {avg['averaged_dev_em']:.2f}; "
                     + ("kept." if avg["kept"] else "not kept, the best epoch's are used."))
    for split, vals in metrics.items():
        if isinstance(vals, dict) and split != "averaging":
            lines.append(f"  - {split}: " + ", ".join(f"{k} {v:.2f}" for k, v in vals.items()))
    lines += ["- Limits: maps are the dataset's reconstruction ("
              + ("fine-grained, `maps-fine/`" if fine else "place-level")
              + f", no landmark attributes); instructions over {mc.max_words} words and maps "
              f"over {mc.max_triplets} triplets are truncated"
              + ("." if fine else "; on place-level maps a behavior plan can fit several "
                 "node paths."),
              *(["- The map and route memories hold only the training maps, keyed by their "
                 "structure: a new or edited map is planned without them"
                 + (", except for the cf counts of the routes driven on it (`routes` in the "
                    "map), which the route memory reads." if mc.route_memory else ".")]
                if mc.decoder == "edge" and mc.memory_dropout < 1.0 else []), ""]
    return "\n".join(lines)


def _scores(model: Any, featurizer: Any, data: Data) -> dict[str, Any]:
    scores, decoded = evaluate_items(model, featurizer.items(*data))
    out = scores.to_dict()
    out["headline"] = scores.headline()
    return out


def _read_record(path: Path) -> dict[str, Any]:
    doc: dict[str, Any] = json.loads(path.read_text("utf-8"))
    return doc


def _record(path: Path, doc: dict[str, Any], log: Callable[[str], None]) -> dict[str, Any]:
    """Write a run's record ``eval.json`` and log its EM on every split."""
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(doc, indent=1) + "\n", encoding="utf-8")
    log(f"  {doc['row']} {doc['kind']}: " + ", ".join(
        f"{s} EM {v['em']:.2f}" for s, v in doc["splits"].items()))
    return doc


def _model_to_remake(plan: Table3, name: str, seed: int, kind: str) -> bool:
    """Whether a recorded run's final model folder is gone while its finished run is still
    here to make it again (the run's best weights and checkpoint, not only its record)."""
    train_dir = plan.run_dir(row(name).runs, seed, kind)
    return (kind == "full" and seed == 0 and not is_model_folder(plan.model_dir(name))
            and all((train_dir / f).exists() for f in ("done.json", "best.pt",
                                                       "checkpoint.pt")))


def _run_row(plan: Table3, name: str, seed: int, kind: str, data: dict[str, Data],
             log: Callable[[str], None]) -> dict[str, Any]:
    folder = plan.run_dir(name, seed, kind)
    eval_path = folder / "eval.json"
    r = row(name)
    if eval_path.exists() and not _model_to_remake(plan, name, seed, kind):
        return _read_record(eval_path)
    mc = replace(r.model, **dict(plan.model_changes))
    tc = r.train_config(seed=seed, base=plan.train_config)
    if plan.max_epochs is not None:
        tc = replace(tc, max_epochs=plan.max_epochs,
                     min_epochs=min(tc.min_epochs, plan.max_epochs))
    train_dir = plan.run_dir(r.runs, seed, kind)  # another row's, when it shares them
    if (kind == "full" and seed == 0 and not r.averaged
            and not (train_dir / "checkpoint.pt").exists()):
        stored = _from_store(plan, name, mc, tc, data, log)
        if stored is not None:
            folder.mkdir(parents=True, exist_ok=True)
            eval_path.write_text(json.dumps(stored, indent=1) + "\n", encoding="utf-8")
            return stored
    log(f"[{time.strftime('%H:%M:%S')}] {name} seed {seed} {kind}: training in {train_dir}")
    result = train_run(train_dir, mc, tc, data["train"], data["dev"], embeddings=r.embeddings,
                       on_epoch=lambda e: log(f"  epoch {e['epoch']}: loss {e['loss']:.3f} "
                                              f"dev EM {e['dev_em']:.2f} ({e['seconds']:.0f}s)"))
    result, averaging = finish_run(result, result.featurizer.items(*data["dev"]),
                                   averaged=r.averaged)
    if averaging:
        log(f"  {name} {kind}: averaged weights dev EM {averaging['averaged_dev_em']:.2f} "
            f"against {averaging['best_dev_em']:.2f} at the best epoch; "
            f"{'kept' if averaging['kept'] else 'not kept'}")
    doc: dict[str, Any] = {"row": name, "seed": seed, "kind": kind,
                           **({"runs_of": r.runs, "averaging": averaging} if averaging else {}),
                           "best_epoch": result.best_epoch, "epochs": len(result.history),
                           "wall_seconds": result.wall_seconds,
                           "epoch_seconds": [h["seconds"] for h in result.history],
                           "splits": _all_scores(result.model, result.featurizer, data)}
    if kind == "full" and seed == 0:
        metrics = {"dev": doc["splits"]["dev"]["headline"], "best_epoch": result.best_epoch,
                   "wall_seconds": result.wall_seconds,
                   **({"averaging": averaging} if averaging else {})}
        save_model(plan.model_dir(name), result.model, result.featurizer, mc, tc, name=name,
                   metrics=metrics, card=model_card(name, mc, metrics, trained_on="train",
                                                    embeddings=r.embeddings,
                                                    fine=plan.fine),
                   weights_dtype=r.weights)
    return _record(eval_path, doc, log)


def _all_scores(model: Any, featurizer: Any, data: dict[str, Data]) -> dict[str, Any]:
    """The scores on dev, and on the held-out maps where ``data`` has them."""
    return {split: _scores(model, featurizer, data[split])
            for split in ("dev", "heldout") if split in data}


def _from_store(plan: Table3, name: str, mc: ModelConfig, tc: TrainConfig,
                data: dict[str, Data], log: Callable[[str], None]) -> dict[str, Any] | None:
    """A full run's record rebuilt from its committed final model, when that model was
    trained with exactly this row's settings: evaluated afresh, with the training time
    and best epoch its ``metrics.json`` recorded (per-epoch history is not stored)."""
    folder = plan.model_dir(name)
    if not is_model_folder(folder):
        return None
    model, featurizer, stored = load_model(folder)
    if stored.model_config != mc or stored.train_config != tc:
        log(f"  {name}: {folder} was trained with other settings; training afresh")
        return None
    log(f"[{time.strftime('%H:%M:%S')}] {name} seed 0 full: scoring the stored model {folder}")
    return {"row": name, "seed": 0, "kind": "full", "source": shown_path(folder),
            "best_epoch": stored.metrics.get("best_epoch"), "epochs": None,
            "wall_seconds": stored.metrics.get("wall_seconds"), "epoch_seconds": [],
            "splits": {"dev": _scores(model, featurizer, data["dev"])}}


def run_table3(plan: Table3, *, train: bool = True, log: Callable[[str], None] = print
               ) -> Path:
    """Train what is missing (unless ``train`` is False), then write the report."""
    for name in plan.rows:
        row(name)
    held, carved = carve_heldout(plan.data_dir, plan.runs_dir / "data" / "heldout",
                                 count=plan.heldout_maps, seed=plan.heldout_seed,
                                 maps_dir=plan.maps_dir)
    full = {split: load_split(plan.data_dir, split, maps_dir=plan.maps_dir)
            for split in ("train", "dev")}
    order = [name for name in ROW_ORDER if name in plan.rows]
    docs: list[dict[str, Any]] = _cached(plan)
    if train:  # every row's final model first, then the held-out-map runs
        for kind, data in (("full", full), ("heldout", carved)):
            if kind not in plan.kinds:
                continue
            for seed in plan.seeds:
                for name in order:
                    ensemble = row(name).ensemble is not None
                    if ensemble and seed != 0:
                        continue  # one record, under seed 0, joins every seed's runs
                    doc = (_run_ensemble(plan, name, kind, data, log) if ensemble
                           else _run_row(plan, name, seed, kind, data, log))
                    docs = [d for d in docs if (d["row"], d["seed"], d["kind"])
                            != (name, seed, kind)] + [doc]
                    write_results(plan, docs, held, full, figures=kind == "full")
    return write_results(plan, _cached(plan), held, full)


def _run_ensemble(plan: Table3, name: str, kind: str, data: dict[str, Data],
                  log: Callable[[str], None]) -> dict[str, Any]:
    """The record of an ensemble row: its member row's runs of every seed (trained first
    where missing) joined into one model, scored like a run; the ``full`` one saved."""
    eval_path = plan.run_dir(name, 0, kind) / "eval.json"
    if eval_path.exists():
        return _read_record(eval_path)
    spec = row(name).ensemble
    if spec is None:
        raise ConfigError(f"{name} is not an ensemble row")
    member_row, seeds = spec
    for seed in seeds:
        if not (plan.run_dir(member_row, seed, kind) / "eval.json").exists():
            _run_row(plan, member_row, seed, kind, data, log)
    dirs = [plan.run_dir(row(member_row).runs, seed, kind) for seed in seeds]
    log(f"[{time.strftime('%H:%M:%S')}] {name} {kind}: joining {member_row} seeds "
        f"{', '.join(map(str, seeds))}")
    members = [replace(load_member(d), source=shown_path(d)) for d in dirs]
    model = ensemble_of(members)
    featurizer = members[0].featurizer
    doc: dict[str, Any] = {"row": name, "seed": 0, "kind": kind,
                           "members": {"row": member_row, "seeds": list(seeds),
                                       "runs": [m.source for m in members]},
                           "best_epoch": None, "epochs": None, "wall_seconds": None,
                           "epoch_seconds": [], "splits": _all_scores(model, featurizer, data)}
    if kind == "full":
        metrics = {"dev": doc["splits"]["dev"]["headline"], "members": doc["members"]}
        command = f"navplan table3 --rows {name} --kinds full"
        save_model(plan.model_dir(name), model, featurizer, members[0].model_config,
                   members[0].train_config, name=name, metrics=metrics,
                   card=ensemble_card(name, members, {"scores": {"dev": metrics["dev"]}},
                                      command), weights_dtype=row(name).weights)
    return _record(eval_path, doc, log)


def _cached(plan: Table3) -> list[dict[str, Any]]:
    """The records of every run the report shows (the retired rows' too, on a whole table)."""
    shown = set(plan.report_rows)
    out = []
    for path in sorted((plan.runs_dir / "table3").glob("*/s*/*/eval.json")):
        doc = json.loads(path.read_text("utf-8"))
        if doc["row"] in shown:
            out.append(doc)
    return out
