"""The part compiled at install: the fake ADS target's front end (fakes/ads/_frontend.c,
_frontend_link.c) and its PLC clock's backup watch (_frontend_watch.c). (The soft PLC's native
backend compiles a program when it first loads it.)

Optional: where it does not build, the install goes on and the target serves every request in
Python (fakes.ads.native says so in one log line).
"""

from setuptools import Extension, setup

setup(
    ext_modules=[
        Extension(
            "fakes.ads._frontend",
            ["fakes/ads/_frontend.c", "fakes/ads/_frontend_link.c", "fakes/ads/_frontend_watch.c"],
            depends=["fakes/ads/_frontend.h"],
            extra_compile_args=["-O2", "-Wall", "-Wextra", "-Wno-unused-parameter"],
            optional=True,
        )
    ]
)
