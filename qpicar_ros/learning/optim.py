"""The DQN's optimisers, SGD and Adam, computed as torch.optim computes them on the CPU with the defaults the
agent uses (the single-tensor path: no momentum, weight decay, amsgrad, maximize, capturable or differentiable),
without torch.optim; and its gradient clipping, as torch.nn.utils.clip_grad_norm_ computes it.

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


def clip_grad_norm(parameters, max_norm: float) -> None:
    """torch.nn.utils.clip_grad_norm_(parameters, max_norm) for parameters on one device and dtype: the same ops as
    its foreach path (the L2 norm of the per-tensor norms; the gradients scaled by min(1, max_norm / (norm +
    1e-6))), without its grouping by device and dtype, which took as long as the arithmetic (test/test_dqn.py)."""
    grads = [p.grad for p in parameters if p.grad is not None]
    total = torch.linalg.vector_norm(torch.stack(torch._foreach_norm(grads, 2.0)), 2.0)
    torch._foreach_mul_(grads, torch.clamp(max_norm / (total + 1e-6), max=1.0))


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
    """torch.optim.Adam(params, lr): the same operations in the same order as its single-tensor CPU update, each
    applied to all parameters in one torch._foreach_ call (on the CPU those run the same per-tensor kernels, so
    the results are bit for bit the same; one call instead of one per parameter is a fifth of a DQN step)."""
    DEFAULTS = ADAM_DEFAULTS

    @torch.no_grad()
    def step(self) -> None:
        group = self.param_groups[0]
        lr, (beta1, beta2), eps = group["lr"], group["betas"], group["eps"]
        params, grads, states = [], [], []
        for i, p in enumerate(self.params):
            if p.grad is None:
                continue
            s = self.state.get(i)
            if s is None:
                s = self.state[i] = {"step": torch.tensor(0.0, dtype=torch.float32),
                                     "exp_avg": torch.zeros_like(p, memory_format=torch.preserve_format),
                                     "exp_avg_sq": torch.zeros_like(p, memory_format=torch.preserve_format)}
            params.append(p)
            grads.append(p.grad)
            states.append(s)
        if not params:
            return
        exp_avgs, exp_avg_sqs = [s["exp_avg"] for s in states], [s["exp_avg_sq"] for s in states]
        steps = [s["step"] for s in states]
        torch._foreach_add_(steps, 1)
        torch._foreach_lerp_(exp_avgs, grads, 1 - beta1)
        torch._foreach_mul_(exp_avg_sqs, beta2)
        torch._foreach_addcmul_(exp_avg_sqs, grads, grads, value=1 - beta2)
        counts = [s.item() for s in steps]
        denoms = torch._foreach_sqrt(exp_avg_sqs)
        torch._foreach_div_(denoms, [(1 - beta2**n) ** 0.5 for n in counts])
        torch._foreach_add_(denoms, eps)
        torch._foreach_addcdiv_(params, exp_avgs, denoms, [-(lr / (1 - beta1**n)) for n in counts])
