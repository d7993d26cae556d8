"""Test-session settings: the networks in these tests are small, so one torch thread is fastest and
keeps the suite from oversubscribing a busy machine."""

import torch

torch.set_num_threads(1)
