"""The paper's reported numbers (Tele-Catch, Tables 2-5 of ``tele-catch.tex``), printed beside ours in
the report and always labelled as the paper's: Isaac Gym, the authors' objects and a human operator,
so they are context, not targets of equality."""
from __future__ import annotations

OBJECTS = ("ball", "bear", "cookie", "cup", "fish", "ipod", "showerhead", "teapot", "truck", "vase")

# Table "Success rate (SR) comparison on all classes" (ShadowHand, 15 trials per object), percent.
SUCCESS_BY_OBJECT = {
    "Tele-Pure": dict(zip(OBJECTS, (20.0, 46.7, 80.0, 26.7, 6.7, 13.3, 60.0, 33.3, 46.7, 20.0))),
    "Tele-Catch": dict(zip(OBJECTS, (46.7, 53.3, 80.0, 46.7, 20.0, 13.3, 80.0, 86.7, 73.3, 46.7))),
}
SUCCESS_MEAN = {"Tele-Pure": 35.3, "Tele-Catch": 54.7}

# Table "Action noise MSE results across different objects".
NOISE_MSE = {
    "DP": dict(zip(OBJECTS, (0.152, 0.145, 0.158, 0.139, 0.136, 0.155, 0.156, 0.156, 0.161, 0.140))),
    "DP3": dict(zip(OBJECTS, (0.150, 0.143, 0.157, 0.133, 0.136, 0.155, 0.159, 0.152, 0.159, 0.136))),
    "DP-U3R": dict(zip(OBJECTS, (0.150, 0.142, 0.155, 0.129, 0.136, 0.154, 0.154, 0.152, 0.158, 0.134))),
}

# Table "Success rate (SR) comparison on Truck", percent.
TRUCK_BACKBONES = {"Open-Loop": 46.7, "RL": 33.3, "Tele-Pure": 46.7, "Tele-Catch(DP)": 60.0,
                   "Tele-Catch(DP3)": 66.7, "Tele-Catch(DP-U3R)": 73.3}

# Table "Generalization analysis": (object, hand) -> (Tele-Pure, Tele-Catch), percent.
GENERALIZATION = {("teapot", "shadow"): (33.3, 86.7), ("teapot", "linker20"): (40.0, 73.3),
                  ("eraser", "shadow"): (53.3, 66.7), ("telephone", "shadow"): (46.7, 53.3),
                  ("bottle", "shadow"): (20.0, 33.3)}

# Paper, Implementation Details: DP-U3R chunk inference on an RTX 4090.
CHUNK_LATENCY_MS_RTX4090 = 41.4
