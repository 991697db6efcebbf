"""The mission's MAVLink dialect for pymavlink: mission-computer/dialect/emitters.xml (the
common set plus EMITTER_REPORT), the XML the Rust side generates its types from with
mavlink-bindgen. `load()` generates the Python module with pymavlink's own generator
(mavgen, MAVLink 2) into a cache directory beside the build outputs and registers it as
`pymavlink.dialects.v20.emitters`, so `mavutil.mavlink_connection(..., dialect="emitters")`
decodes every common message as before and EMITTER_REPORT too.

By hand, the same: python3 -m pymavlink.tools.mavgen --lang=Python3 --wire-protocol=2.0 \
    --output=emitters.py mission-computer/dialect/emitters.xml
"""
import contextlib
import importlib.util
import os
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
XML = os.path.join(ROOT, "mission-computer", "dialect", "emitters.xml")
NAME = "pymavlink.dialects.v20.emitters"


def load(cache_dir=None):
    """The generated dialect module (generated once per XML change), registered under NAME."""
    if NAME in sys.modules:
        return sys.modules[NAME]
    os.environ.setdefault("MAVLINK20", "1")
    from pymavlink.generator import mavgen

    cache_dir = cache_dir or os.path.join(ROOT, "target", "pymavlink")
    os.makedirs(cache_dir, exist_ok=True)
    out = os.path.join(cache_dir, "emitters.py")
    sources = [os.path.join(os.path.dirname(XML), f)
               for f in ("emitters.xml", "common.xml", "standard.xml", "minimal.xml")]
    if not os.path.exists(out) or os.path.getmtime(out) < max(os.path.getmtime(s) for s in sources):
        opts = mavgen.Opts(out, wire_protocol="2.0", language="Python3", validate=True)
        # mavgen narrates on standard output, which a tool's --json owns.
        with contextlib.redirect_stdout(sys.stderr if os.environ.get("MAVGEN_VERBOSE") else open(os.devnull, "w")):
            ok = mavgen.mavgen(opts, [XML])
        if not ok:
            raise RuntimeError(f"mavgen could not generate {XML}")
    spec = importlib.util.spec_from_file_location(NAME, out)
    module = importlib.util.module_from_spec(spec)
    sys.modules[NAME] = module
    spec.loader.exec_module(module)
    import pymavlink.dialects.v20 as v20  # mavutil looks the dialect up as an attribute too

    v20.emitters = module
    return module
