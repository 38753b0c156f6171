"""``slabmodes run``: run a scene (a TOML file or a built-in scene name) and write its outputs."""
from __future__ import annotations

from ._common import check_destination, entry_point

COMMAND = "run"
HELP = "run a scene: a TOML file or a built-in scene name (default: the quick scene); --list names them"


def add_arguments(parser):
    parser.add_argument("scene", nargs="?", metavar="SCENE",
                        help="scene file (.toml) or built-in scene name (default: quick)")
    parser.add_argument("--output", metavar="DIR",
                        help="output folder (default: ./slabmodes-output/<scene name>)")
    parser.add_argument("--overwrite", action="store_true", help="replace an existing output folder")
    parser.add_argument("--quiet", action="store_true",
                        help="no progress on stderr; print only the output folder")
    parser.add_argument("--list", action="store_true", help="list the built-in scenes and exit")
    parser.add_argument("--check", action="store_true", help="validate the scene and exit without computing")
    parser.add_argument("--cache-dir", metavar="DIR",
                        help="per-k-point cache (default: $SLABMODES_CACHE or ~/.cache/slabmodes)")
    parser.add_argument("--no-cache", action="store_true", help="neither read nor write the cache")


def run(args) -> int:
    from ..scene import DEFAULT_SCENE, builtin_scenes, default_cache_dir, default_output_dir, load_scene, run_scene

    from .._validate import exclusive

    exclusive("--cache-dir", "--no-cache", args.cache_dir is not None, args.no_cache)
    for given, option in ((args.scene is not None, "SCENE"), (args.check, "--check"), (args.output is not None, "--output"),
                          (args.overwrite, "--overwrite")):
        exclusive("--list", option, args.list, given, "--list only names the built-in scenes")
    for given, option in ((args.output is not None, "--output"), (args.overwrite, "--overwrite"),
                          (args.cache_dir is not None, "--cache-dir")):
        exclusive("--check", option, args.check, given, "--check computes and writes nothing")
    if args.list:
        scenes = builtin_scenes()
        width = max(map(len, scenes))
        for name, description in scenes.items():
            print(f"{name:<{width}}  {description}")
        return 0
    scene = load_scene(args.scene or DEFAULT_SCENE)
    if args.check:
        print(f"{scene.source}: valid scene {scene.name!r} with outputs {', '.join(scene.outputs)}")
        return 0
    if args.cache_dir and not args.no_cache:
        check_destination(args.cache_dir, folder=True)  # a cache the user named must be usable
    cache = None if args.no_cache else (args.cache_dir or default_cache_dir())
    result = run_scene(scene, args.output if args.output else default_output_dir(scene), overwrite=args.overwrite,
                       progress=not args.quiet, cache_dir=cache)
    if result is None:  # an MPI rank other than 0: rank 0 reports
        return 0
    if args.quiet:
        print(result.output_dir)
    else:
        print(f"scene {scene.name}: {scene.description}" if scene.description else f"scene {scene.name}")
        for line in result.summary():
            print(line)
    return 0


main = entry_point(COMMAND)
