"""The online edition: the experiments in a participant's browser. `build.py`
writes a self-contained static site from a protocol, the shipped series and the GL
renderer's own shaders; `static/` holds its scripts (the model and the WebGL2 renderer in
JavaScript) and `vendor/` the libraries it carries (jsPsych)."""
