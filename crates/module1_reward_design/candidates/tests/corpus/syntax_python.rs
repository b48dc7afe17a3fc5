// expect: syntax
// why: The model answered in Python.
def compute_reward(s):
    return torch.exp(-s.base_lin_vel[0])
