"""The DQN's optimisers, SGD and Adam, computed as torch.optim computes them on the CPU with the defaults the
agent uses (the single-tensor path: no momentum, weight decay, amsgrad, maximize, capturable or differentiable),
without torch.optim.

Why: constructing a torch.optim optimiser imports torch._dynamo (1.5 to 2.5 s of the DQN agent's start-up on a
2-core machine, issue 23) and each of its steps runs several Python layers around two tensor ops. The state
dicts are torch.optim's own (the same keys, tensors and group fields), so checkpoints load either way.
test/test_dqn.py pins the updates to torch.optim's, bit for bit.
"""
import torch

# The group fields torch.optim 2.x writes into a state dict, with the defaults the agent runs on.
SGD_DEFAULTS = {"momentum": 0, "dampening": 0, "weight_decay": 0, "nesterov": False, "maximize": False,
                "foreach": None, "differentiable": False, "fused": None}
ADAM_DEFAULTS = {"betas": (0.9, 0.999), "eps": 1e-08, "weight_decay": 0, "amsgrad": False, "maximize": False,
                 "foreach": None, "capturable": False, "differentiable": False, "fused": None,
                 "decoupled_weight_decay": False}


class _Optimizer:
    DEFAULTS: dict = {}

    def __init__(self, params, lr: float):
        self.params = list(params)
        self.param_groups = [{"lr": lr, **self.DEFAULTS, "params": self.params}]
        self.state: dict[int, dict] = {}  # by the parameter's index, as in torch.optim's state dicts

    def zero_grad(self) -> None:
        for p in self.params:
            p.grad = None  # torch.optim's default (set_to_none)

    def state_dict(self) -> dict:
        group = {k: v for k, v in self.param_groups[0].items() if k != "params"}
        return {"state": {i: dict(s) for i, s in self.state.items()},
                "param_groups": [{**group, "params": list(range(len(self.params)))}]}

    def load_state_dict(self, state_dict) -> None:
        """As torch.optim's: one group over the same parameters (ValueError otherwise); its fields replace the
        group's, its state tensors are copied (`step` kept as saved, the others cast to their parameter's dtype)."""
        groups = state_dict["param_groups"]
        if len(groups) != 1 or len(groups[0]["params"]) != len(self.params):
            raise ValueError("loaded state dict has a different number of parameter groups or parameters")
        saved = groups[0]["params"]
        state = {}
        for key, values in state_dict["state"].items():
            p = self.params[saved.index(key)]
            state[saved.index(key)] = {k: (v.clone() if k == "step" else v.to(dtype=p.dtype, device=p.device,
                                                                                copy=True))
                                       if isinstance(v, torch.Tensor) else v for k, v in values.items()}
        self.state = state
        self.param_groups = [{**{k: v for k, v in groups[0].items() if k != "params"}, "params": self.params}]


class SGD(_Optimizer):
    """torch.optim.SGD(params, lr): p <- p - lr * grad."""
    DEFAULTS = SGD_DEFAULTS

    @torch.no_grad()
    def step(self) -> None:
        lr = self.param_groups[0]["lr"]
        for p in self.params:
            if p.grad is not None:
                p.add_(p.grad, alpha=-lr)


class Adam(_Optimizer):
    """torch.optim.Adam(params, lr): the same operations in the same order as its single-tensor CPU update."""
    DEFAULTS = ADAM_DEFAULTS

    @torch.no_grad()
    def step(self) -> None:
        group = self.param_groups[0]
        lr, (beta1, beta2), eps = group["lr"], group["betas"], group["eps"]
        for i, p in enumerate(self.params):
            grad = p.grad
            if grad is None:
                continue
            s = self.state.get(i)
            if s is None:
                s = self.state[i] = {"step": torch.tensor(0.0, dtype=torch.float32),
                                     "exp_avg": torch.zeros_like(p, memory_format=torch.preserve_format),
                                     "exp_avg_sq": torch.zeros_like(p, memory_format=torch.preserve_format)}
            exp_avg, exp_avg_sq = s["exp_avg"], s["exp_avg_sq"]
            s["step"] += 1
            exp_avg.lerp_(grad, 1 - beta1)
            exp_avg_sq.mul_(beta2).addcmul_(grad, grad, value=1 - beta2)
            step = s["step"].item()
            step_size = lr / (1 - beta1**step)
            denom = (exp_avg_sq.sqrt() / (1 - beta2**step) ** 0.5).add_(eps)
            p.addcdiv_(exp_avg, denom, value=-step_size)
