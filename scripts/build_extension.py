"""Build the VidMocap extension zips: fetch the wheels, list them in the manifest, build, validate.

    python scripts/build_extension.py [--blender "blender"] [--out-dir dist]
                                      [--platforms linux-x64 ...] [--python-versions 3.11 3.13]

1. ``pip download --only-binary=:all: --no-deps --platform TAG --python-version V`` of
   opencv-python-headless and scipy for every Blender platform and Python version into
   build/wheels/PLATFORM/VERSION (a cache: present wheels are not fetched again). numpy is not shipped: every
   Blender bundles it (and scipy 1.14 / OpenCV 4.10 work with its 1.26 and 2.x).
   Python versions: 3.11 for Blender 4.2 to 5.0; 3.13 for Blender 5.1 and later, and for
   distribution builds of older Blender on Python 3.13 (Debian trixie's 4.3).
   OpenCV's wheels are abi3 (one per platform for every Python 3); scipy's are per version.
2. Writes the wheel list (``wheels = [...]``) and ``platforms`` into the manifest: the repository's
   blender_manifest.toml when building every platform (the default), else only the staged copy.
3. Stages the extension (manifest, root __init__.py, vidmocap_addon/, core/, wheels/, and
   models/ with the landmark model and its licence, ``python -m core model fetch``'s files) in
   build/stage (removed after a successful build), runs ``blender --command extension validate`` on it and
   ``blender --command extension build --split-platforms`` into --out-dir, then validates each zip.

Needs Blender 4.2 or later: ``blender`` on PATH, or --blender, a command line, e.g.
"/work/shared/tools/blender-chroot blender" for the chroot's 4.3; and pip with network access
for step 1. Exits 2 with one line on failure (Blender missing included, checked before any
download).
"""

import argparse
import os
import re
import shlex
import shutil
import subprocess
import sys

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PACKAGES = ("opencv-python-headless==4.10.0.84", "scipy==1.14.1")
# Blender platform -> pip --platform tags (newest first; pip also accepts older macOS versions)
PLATFORM_TAGS = {
    "linux-x64": ("manylinux2014_x86_64",),
    "windows-x64": ("win_amd64",),
    "macos-x64": ("macosx_12_0_x86_64",),
    "macos-arm64": ("macosx_12_0_arm64",),
}
PYTHON_VERSIONS = ("3.11", "3.13")
SOURCES = ("blender_manifest.toml", "__init__.py", "vidmocap_addon", "core")


class BuildError(Exception):
    pass


def run(command, what):
    print("+", " ".join(shlex.quote(c) for c in command), flush=True)
    try:
        done = subprocess.run(command, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                              text=True)
    except OSError as err:
        raise BuildError(f"{what}: cannot run {command[0]!r} ({err.strerror})") from None
    print(done.stdout, end="", flush=True)
    if done.returncode != 0:
        raise BuildError(f"{what} failed (exit {done.returncode})")
    return done.stdout


def blender_command(text):
    """The --blender command line as a list; raises BuildError when its program is not found."""
    command = shlex.split(text)
    if not command:
        raise BuildError("--blender is empty: give the command that runs Blender 4.2 or later")
    if shutil.which(command[0]) is None:
        raise BuildError(f"{command[0]!r} not found: put Blender 4.2 or later on PATH, or give "
                         "--blender \"/path/to/blender\"")
    return command


def fetch_wheels(cache, platforms, python_versions):
    """Download the wheels for every platform x Python version; returns {file name: path}.

    Each combination has its own folder under ``cache`` (pip skips files already there), so the
    folder holds exactly what pip chose for it.
    """
    wheels = {}
    for platform in platforms:
        for version in python_versions:
            dest = os.path.join(cache, platform, version)
            os.makedirs(dest, exist_ok=True)
            command = [sys.executable, "-m", "pip", "download", "--quiet", "--only-binary=:all:",
                       "--no-deps", "--implementation", "cp", "--python-version", version,
                       "--dest", dest]
            for tag in PLATFORM_TAGS[platform]:
                command += ["--platform", tag]
            run(command + list(PACKAGES), f"pip download for {platform} / Python {version}")
            found = [f for f in os.listdir(dest) if f.endswith(".whl")]
            for package in PACKAGES:
                dist, version_pin = package.split("==")
                prefix = f"{dist.replace('-', '_')}-{version_pin}-"
                if not any(f.startswith(prefix) for f in found):
                    raise BuildError(f"no {package} wheel for {platform} / Python {version}")
            wheels.update({f: os.path.join(dest, f) for f in found})
    return dict(sorted(wheels.items()))


def manifest_with(text, wheels, platforms):
    """The manifest text with its ``wheels`` and ``platforms`` lists replaced."""
    wheel_lines = "".join(f'  "./wheels/{name}",\n' for name in wheels)
    text = re.sub(r"(?ms)^wheels = \[.*?\]\n", f"wheels = [\n{wheel_lines}]\n", text, count=1)
    platform_line = "platforms = [" + ", ".join(f'"{p}"' for p in platforms) + "]\n"
    if re.search(r"(?m)^platforms = ", text):
        text = re.sub(r"(?m)^platforms = .*\n", platform_line, text, count=1)
    else:
        text = text.replace("\nwheels = [", f"\n{platform_line}wheels = [", 1)
    return text


def stage(stage_dir, manifest_text, wheels):
    if os.path.exists(stage_dir):
        shutil.rmtree(stage_dir)
    os.makedirs(os.path.join(stage_dir, "wheels"))
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc")
    for name in SOURCES[1:]:
        src = os.path.join(REPO, name)
        if os.path.isdir(src):
            shutil.copytree(src, os.path.join(stage_dir, name), ignore=ignore)
        else:
            shutil.copy2(src, stage_dir)
    with open(os.path.join(stage_dir, "blender_manifest.toml"), "w", encoding="utf-8") as f:
        f.write(manifest_text)
    for name, path in wheels.items():
        shutil.copy2(path, os.path.join(stage_dir, "wheels", name))


def stage_model(stage_dir):
    """Bundle the landmark model and its licence into the staged extension's models/ folder
    (``core.tracks.landmarks.model.BUNDLED_DIR``), fetched once into the user cache if need be."""
    sys.path.insert(0, REPO)
    from core.errors import VidmocapError
    from core.tracks.landmarks import model

    try:
        path = model.fetch_model(log=lambda line: print(line, file=sys.stderr))
    except VidmocapError as err:
        raise BuildError(f"the landmark model: {err}") from None
    folder = os.path.join(stage_dir, os.path.basename(model.BUNDLED_DIR))
    os.makedirs(folder, exist_ok=True)
    shutil.copy2(path, os.path.join(folder, model.MODEL_FILE))
    shutil.copy2(os.path.join(os.path.dirname(path), model.LICENCE_FILE),
                 os.path.join(folder, model.LICENCE_FILE))


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--blender", default="blender", help="command that runs Blender 4.2+")
    parser.add_argument("--out-dir", default=os.path.join(REPO, "dist"))
    parser.add_argument("--platforms", nargs="+", default=list(PLATFORM_TAGS),
                        choices=list(PLATFORM_TAGS))
    parser.add_argument("--python-versions", nargs="+", default=list(PYTHON_VERSIONS))
    args = parser.parse_args(argv)
    build = os.path.join(REPO, "build")
    cache = os.path.join(build, "wheels")
    try:
        blender = blender_command(args.blender)
        wheels = fetch_wheels(cache, args.platforms, args.python_versions)
        manifest_path = os.path.join(REPO, "blender_manifest.toml")
        with open(manifest_path, encoding="utf-8") as f:
            text = manifest_with(f.read(), wheels, args.platforms)
        if set(args.platforms) == set(PLATFORM_TAGS):
            with open(manifest_path, "w", encoding="utf-8") as f:
                f.write(text)
        stage_dir = os.path.join(build, "stage")
        stage(stage_dir, text, wheels)
        stage_model(stage_dir)
        run(blender + ["--command", "extension", "validate", stage_dir], "extension validate")
        os.makedirs(args.out_dir, exist_ok=True)
        out_dir = os.path.abspath(args.out_dir)
        output = run(blender + ["--command", "extension", "build", "--source-dir", stage_dir,
                                "--output-dir", out_dir, "--split-platforms"], "extension build")
        zips = sorted(os.path.join(out_dir, f) for f in os.listdir(out_dir)
                      if f.startswith("vidmocap-") and f.endswith(".zip")
                      and any(f"-{p.replace('-', '_')}" in f or p in f for p in args.platforms))
        if not zips:
            raise BuildError(f"extension build wrote no zip into {out_dir}:\n{output}")
        for path in zips:
            run(blender + ["--command", "extension", "validate", path], f"validate {path}")
    except BuildError as err:
        print(f"build_extension: error: {err}", file=sys.stderr)
        return 2
    shutil.rmtree(stage_dir)  # the zips hold it all (the wheel cache stays for the next build)
    for path in zips:
        print(f"built {path} ({os.path.getsize(path) / 1e6:.1f} MB)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
