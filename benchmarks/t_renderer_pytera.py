#!/usr/bin/env python3
"""acados's t_renderer with the Tera engine of the pytera package (PyPI), for acados_template
where the t_renderer binary cannot be downloaded or built (benchmarks/bench_acados.py).

    cp benchmarks/t_renderer_pytera.py $ACADOS_SOURCE_DIR/bin/t_renderer
    chmod +x $ACADOS_SOURCE_DIR/bin/t_renderer

The command line of acados/tera_renderer: t_renderer TEMPLATE_GLOB TEMPLATE_FILE JSON_FILE
OUT_FILE renders TEMPLATE_FILE (a name relative to the glob's templates) with the JSON file's
object as its context; --version answers as t_renderer 0.2.1, the version acados_template
asks for.
"""

from __future__ import annotations

import json
import sys

VERSION = "0.2.1"


def main(argv: list[str]) -> int:
    if len(argv) == 1 and argv[0] in ("--version", "-V"):
        print(f"t_renderer {VERSION}")
        return 0
    if len(argv) != 4:
        print("error: usage: t_renderer TEMPLATE_GLOB TEMPLATE_FILE JSON_FILE OUT_FILE")
        return 2
    import pytera

    template_glob, template_file, json_file, out_file = argv
    with open(json_file) as f:
        context = json.load(f)
    try:
        text = pytera.PyTera(template_glob).render_template(template_file, **context)
    except Exception as e:  # Tera's parse and render errors
        print(f"Error: {e}")
        return 1
    with open(out_file, "w") as f:
        f.write(text)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
