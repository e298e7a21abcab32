"""``volskel data stk``: a RigNet-layout dataset of the characters in Debian's ``supertuxkart-data``."""

from __future__ import annotations

import fnmatch
import json
from pathlib import Path

import numpy as np

from ...errors import InputError
from ...io.mesh import format_obj
from ...io.rignet import format_rignet
from ...util import progress, write_text_atomic
from ..debian import package_deb, untar_deb
from .convert import convert_spm
from .spm import parse_spm

PACKAGE = "supertuxkart-data"
DATA_IN_DEB = "./usr/share/games/supertuxkart/data/"
COPYRIGHT_IN_DEB = "./usr/share/doc/supertuxkart-data/copyright"
SPLIT_FILE = Path(__file__).with_name("split.json")

#: The character rigs of STK 1.4, each checked by eye on its three-view picture:
#: file (under data/) -> (id, character, category). A character's variants share a character.
CHARACTERS = {
    "karts/adiumy/adiumy.spm": ("adiumy", "adiumy", "human"),
    "karts/amanda/amanda.spm": ("amanda", "amanda", "human"),
    "karts/gavroche/gavroche.spm": ("gavroche", "gavroche", "human"),
    "karts/gnu/gnu.spm": ("gnu", "gnu", "human"),
    "karts/kiki/kiki.spm": ("kiki", "kiki", "human"),
    "karts/konqi/konqi.spm": ("konqi", "konqi", "human"),
    "karts/nolok/nolok.spm": ("nolok", "nolok", "human"),
    "karts/pidgin/pidgin.spm": ("pidgin", "pidgin", "human"),
    "karts/suzanne/suzanne.spm": ("suzanne", "suzanne", "human"),
    "karts/tux/tux.spm": ("tux", "tux", "human"),
    "library/stklib_aztekGirlCheering_a/stklib_aztekGirlCheering_a_main.spm": ("aztek_girl", "aztek_girl", "human"),
    "library/stklib_beachGuy_a/stklib_beachGuy_a_main.spm": ("beach_guy", "beach_guy", "human"),
    "library/stklib_beachWomen_a/stklib_beachWomen_a_main.spm": ("beach_woman", "beach_woman", "human"),
    "library/stklib_gnuMeditation_a/stklib_gnuMeditation_a_main.spm": ("gnu_meditation", "gnu", "human"),
    "library/stklib_kiki_a/stklib_kiki_a_main.spm": ("kiki_standing", "kiki", "human"),
    "library/stklib_konqi_a/stklib_konqi_a_main.spm": ("konqi_standing", "konqi", "human"),
    "library/stklib_monkeyCheering_a/stklib_monkeyCheering_a_main.spm": ("monkey_cheering", "monkey", "human"),
    "library/stklib_silvianGirl_a/stklib_silvianGirl_a_main.spm": ("silvian_girl", "silvian_girl", "human"),
    "library/stklib_wilbertSecurity_a/stklib_wilbertSecurity_a_main.spm": ("wilbert_security", "wilbert", "human"),
    "tracks/ancient_colosseum_labyrinth/Nolok.spm": ("nolok_colosseum", "nolok", "human"),
    "tracks/ancient_colosseum_labyrinth/Sara.spm": ("sara_colosseum", "sara", "human"),
    "tracks/endcutscene/EndingGNU.spm": ("gnu_ending", "gnu", "human"),
    "tracks/introcutscene/Gnu_intro.spm": ("gnu_intro", "gnu", "human"),
    "tracks/introcutscene/Nolok_intro.spm": ("nolok_intro", "nolok", "human"),
    "tracks/introcutscene2/Nolok_intro.spm": ("nolok_intro_2", "nolok", "human"),
}
#: Rigged files (more than 3 bones) that are not used, and why (checked by eye on STK 1.4).
NOT_USED = {
    "karts/emule/emule.spm": "a kart part far in front is weighted to the driver's hand",
    "karts/puffy/puffy.spm": "the kart's roof is weighted to the driver's bones",
    "karts/sara_the_racer/pepper.spm": "the broom she rides is weighted to her bones",
    "karts/sara_the_wizard/sara.spm": "the broom she rides is weighted to her bones",
    "karts/wilber/wilber.spm": "kart parts (a box and a wheel behind) are weighted to the driver's bones",
    "karts/xue/xue.spm": "the kart's frame is weighted to the driver's bones",
    "karts/kiki/kiki_tail.spm": "a kart accessory (a tail), not a character",
    "karts/konqi/konqi_scarf.spm": "a kart accessory (a scarf), not a character",
    "karts/gnu/Carpet.spm": "a flying carpet, not a character",
    "library/stklib_bird_a/stklib_bird_a_main.spm": "two flat wing planes on one bone: no body to rig",
    "library/stklib_redCrab_a/stklib_redCrab_a_main.spm": "only the claws are rigged (legs and body have no bones)",
    "library/stklib_steamLocomotive_a/stklib_steamengine_a.spm": "a machine",
    "tracks/black_forest/stklib_steamengine.spm": "a machine",
    "tracks/endcutscene/EndingTux.spm": "lies in the kart: most of the body goes with the kart's bones",
    "tracks/introcutscene2/TuxIntro.spm": "lies on its back on the kart's seat: the body is cut with the kart",
    "tracks/endcutscene/Rope.spm": "a rope",
    "tracks/gplose/garage_door.spm": "a door",
    "tracks/ravenbridge_mansion/ghost.spm": "a cloth sheet on three bones: no body parts",
    "models/blue_flag.spm": "a flag", "models/red_flag.spm": "a flag", "models/parachute.spm": "a parachute",
    "models/swatter.spm": "a fly swatter", "models/swatter_anim.spm": "a fly swatter",
    "models/thunderbird.spm": "the bird is fused with the start-light board it carries",
}


def locate_data(cache: Path, deb: Path | None = None) -> Path:
    """The package's ``data`` folder (its .spm files) and copyright file, unpacked under ``cache``
    from ``deb`` or from a .deb fetched with ``apt-get download supertuxkart-data``."""
    cache.mkdir(parents=True, exist_ok=True)
    root = cache / "unpacked"
    done = root / ".complete"
    if done.is_file():
        return root
    deb = package_deb(cache, PACKAGE, "630 MB", deb)
    print(f"unpacking the .spm files of {deb.name} ...")
    root.mkdir(parents=True, exist_ok=True)
    if untar_deb(deb, ["-C", str(root), "--wildcards", "*.spm", COPYRIGHT_IN_DEB]) or \
            not (root / COPYRIGHT_IN_DEB).is_file():
        raise InputError(f"{deb.name} is not the {PACKAGE} package")
    done.write_text(deb.name)
    return root


def licences(copyright_text: str) -> list[tuple[list[str], str, str]]:
    """The paragraphs of a machine-readable Debian copyright file: (file globs, copyright, licence)."""
    out = []
    for block in copyright_text.split("\n\n"):
        fields: dict[str, str] = {}
        key = None
        for line in block.splitlines():
            if line[:1] in (" ", "\t") and key:
                fields[key] += "\n" + line.strip()
            elif ":" in line:
                key, value = line.split(":", 1)
                fields[key] = value.strip()
        if "Files" in fields and "License" in fields:
            out.append((fields["Files"].split(), fields.get("Copyright", "").strip(), fields["License"].splitlines()[0]))
    return out


def licence_of(path: str, paragraphs: list[tuple[list[str], str, str]]) -> tuple[str, str]:
    """(licence, copyright) of ``path`` (relative to the source tree): the last paragraph whose
    globs match, as the format says."""
    found = ("", "")
    for globs, holder, licence in paragraphs:
        if any(fnmatch.fnmatchcase(path, g) for g in globs):
            found = (licence, holder.splitlines()[0] if holder else "")
    return found


def rigged_files(data: Path) -> list[str]:
    """Every .spm under ``data`` with an armature of more than 3 bones, relative to it."""
    out = []
    for p in sorted(data.rglob("*.spm")):
        try:
            mesh = parse_spm(p.read_bytes(), p.name)
        except InputError:
            continue
        if sum(len(a.names) for a in mesh.armatures) > 3:
            out.append(p.relative_to(data).as_posix())
    return out


def split_by_character(characters: dict[str, str]) -> dict[str, list[str]]:
    """The committed split (by character, so no character's variants straddle train and val)."""
    split = json.loads(SPLIT_FILE.read_text())
    val_chars = set(split["val_characters"])
    return {"train": sorted(i for i, c in characters.items() if c not in val_chars),
            "val": sorted(i for i, c in characters.items() if c in val_chars)}


def build_stk(out: Path, cache: Path, deb: Path | None = None, previews: bool = True) -> dict:
    """Write ``out/obj``, ``out/rig_info``, ``out/meta.json``, ``out/split.json`` and one
    ``out/check/<id>.png`` per rig (mesh, joints, bones in three views); returns a summary."""
    root = locate_data(cache, deb)
    data = root / DATA_IN_DEB
    paragraphs = licences((root / COPYRIGHT_IN_DEB).read_text(errors="replace"))
    files = rigged_files(data)
    (out / "obj").mkdir(parents=True, exist_ok=True)
    (out / "rig_info").mkdir(parents=True, exist_ok=True)
    if previews:
        (out / "check").mkdir(parents=True, exist_ok=True)
    models, skipped, characters = {}, {}, {}
    for rel in progress(files, desc="STK rigs", unit="model"):
        if rel not in CHARACTERS:
            skipped[rel] = NOT_USED.get(rel, "not in the list of characters checked by eye")
            continue
        mid, character, category = CHARACTERS[rel]
        rig = convert_spm(parse_spm((data / rel).read_bytes(), rel))
        if isinstance(rig, str):
            skipped[rel] = rig
            continue
        licence, holder = licence_of("data/" + rel, paragraphs)
        write_text_atomic(out / "obj" / f"{mid}.obj",
                          format_obj(rig.vertices, rig.faces, 6, f"SuperTuxKart data/{rel}: {licence}, {holder}"))
        write_text_atomic(out / "rig_info" / f"{mid}.txt", format_rignet(rig.skeleton))
        if previews:
            from ...viz import save_rig_preview

            save_rig_preview(out / "check" / f"{mid}.png", rig.vertices, rig.faces, rig.skeleton,
                             title=f"{mid} ({rel}): {len(rig.skeleton)} joints", views=("front", "side", "top"))
        characters[mid] = character
        models[mid] = {"category": category, "character": character, "file": f"data/{rel}",
                       "licence": licence, "copyright": holder, "vertices": len(rig.vertices),
                       "faces": len(rig.faces), "joints": len(rig.skeleton), "dropped_faces": rig.dropped_faces,
                       "dropped_bones": rig.dropped_bones, "faces_flipped": rig.flipped}
    missing = sorted(set(CHARACTERS) - set(files))
    if missing:
        raise InputError(f"the package lacks {missing[:3]}: not the STK 1.4 data this importer was checked on")
    split = split_by_character(characters)
    for mid in models:
        models[mid]["split"] = "val" if mid in split["val"] else "train"
    meta = {"source": f"Debian {PACKAGE}, SuperTuxKart art (licences per model)",
            "frame": "+y up, +z front, right-handed (the game's x mirrored), game units",
            "models": models, "skipped": skipped}
    write_text_atomic(out / "meta.json", json.dumps(meta, indent=1))
    write_text_atomic(out / "split.json", json.dumps(split, indent=1))
    per_source = {}
    for m in models.values():
        src = m["file"].split("/")[1]
        per_source[src] = per_source.get(src, 0) + 1
    return {"models": len(models), "characters": len(set(characters.values())), "skipped": len(skipped),
            "per_source": per_source, "per_category": {c: sum(1 for m in models.values() if m["category"] == c)
                                                       for c in sorted({m["category"] for m in models.values()})},
            "per_split": {k: len(v) for k, v in split.items()},
            "joints": [int(np.min([m["joints"] for m in models.values()])), int(np.max([m["joints"] for m in models.values()]))]}
