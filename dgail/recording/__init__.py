"""Recording demonstrations: what drives the envs to produce them, above the data layer.

`experts`: an expert's demonstrations (`dgail demos record`): a policy file (the builtin experts,
a checkpoint, a run) or the scripted keyboard demonstrator of dgail.teleop, stepped through the
vectorised envs. `cameras`: camera frames of recorded episodes, replayed in worker processes
(dgail.render), for a recording with --camera and for an HDF5 export that renders them afresh.
A person's own recording (`dgail demos teleop`) is dgail.teleop's.

The layers, each importing only those below it: dgail.data (formats: read, write, validate, the
resumable parts of a recording in progress) < dgail.render < dgail.teleop < dgail.recording <
dgail.methods, dgail.api and the CLI. Nothing here trains.
"""
