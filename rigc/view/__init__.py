"""`rigc view`: the rig in the browser, drawn from rigc's own evaluation.

scene (what the page draws, from program.rig and the ops' guides) -> session (one viewed
spec: recompiles, checks requests, caches frame blocks) -> server (starlette + uvicorn +
watchfiles, loopback only) and report (the static, self-contained HTML). The page itself
is plain ES modules in static/, with three.js vendored in static/vendor/.
"""
