"""One source per fact: a parameter added to the specs (vsa2gen/params.py MODEL_PARAMS) reaches the
Python dataclass, the C struct with its documentation, the parameter check, and the runtime's copy
and clear, with no other edit. The test adds one to a temporary copy of the package and checks each."""
import shutil
import subprocess
import textwrap
from pathlib import Path

import package_copy
import pytest

NEW_SPEC = '    ParamSpec("kx", "spec propagation test", "torque", lower=0.0, strict=False, default=2.5),\n'


@pytest.fixture(scope="module")
def copy(tmp_path_factory) -> Path:
    dst = package_copy.make(tmp_path_factory, "specs")
    params = dst / "vsa2gen" / "params.py"
    text = params.read_text()
    anchor = text.index("\n)\n", text.index("MODEL_PARAMS: tuple[ParamSpec, ...] = ("))
    params.write_text(text[:anchor + 1] + NEW_SPEC + text[anchor + 1:])
    return dst


def test_new_spec_reaches_the_dataclass(copy) -> None:
    out = package_copy.python(copy, """
        from dataclasses import fields
        from vsa2gen import params
        assert [f.name for f in fields(params.Params)][-2:] == ["kx", "units"]
        assert params.Params().kx == 2.5 and params.PAPER.kx == 2.5
        assert "kx: spec propagation test [torque], >= 0; default 2.5." in params.Params.__doc__
        assert params.PAPER.as_dict()["kx"] == 2.5 and len(params.PAPER.as_tuple()) == len(params.ALL_PARAMS)
        try:
            params.Params(kx=-1.0)
        except ValueError as e:
            print(e)
        """)
    assert "parameter kx=-1.0 is invalid: must be >= 0" in out


def test_new_spec_reaches_the_c_struct_check_and_runtime(copy, tmp_path) -> None:
    package_copy.python(copy, """
        from pathlib import Path
        from vsa2gen import render
        render.write(render.render(), Path("generated"))
        """)
    h = (copy / "generated" / "vsa2.h").read_text()
    c = (copy / "generated" / "vsa2.c").read_text()
    assert "vsa2_real kx;" in h and "/* spec propagation test [torque], >= 0 */" in h  # struct and its docs
    assert "X(mgd) X(kx)" in h  # the field list the runtime visits
    assert "p->kx" in c  # checked by vsa2_params_check, copied by the observer
    # The runtime's copy and clear (static functions: the test includes the runtime source).
    prog = tmp_path / "t.c"
    prog.write_text(textwrap.dedent("""
        #include "vsa2_runtime.c"
        #include <stdio.h>
        int main(void)
        {
            vsa2_runtime_config s, d;
            vsa2_runtime rt;
            rt_zero_config(&s);
            rt_zero_config(&d);
            s.params.kx = VSA2_R(3.5);
            rt_copy_config(&d, &s);
            if (d.params.kx != VSA2_R(3.5)) return 1;
            rt_zero_config(&d);
            if (d.params.kx != VSA2_R(0.0)) return 2;
            rt.obs.p.kx = VSA2_R(1.0);
            rt_zero(&rt);
            if (rt.obs.p.kx != VSA2_R(0.0)) return 3;
            puts("ok");
            return 0;
        }
        """))
    exe = tmp_path / "t"
    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        pytest.skip("no C compiler")
    res = subprocess.run([cc, "-std=c99", "-Wall", "-Werror", "-Wno-unused-function", "-I", str(copy / "generated"),
                          "-I", str(copy / "c_runtime"), str(prog), str(copy / "generated" / "vsa2.c"), "-lm",
                          "-o", str(exe)], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    run = subprocess.run([str(exe)], capture_output=True, text=True)
    assert run.returncode == 0 and run.stdout == "ok\n", run.returncode
