"""Dataset I/O shared by the counterfactual swap, the recorder and the synthesis pipeline.

It sits below ``counterfactual/``, ``envs/`` and ``synthesis/`` so that none of them imports another
for it: the frame store (counterfactual frames kept beside a dataset) and episode reading/writing
through LeRobot's dataset API.
"""
