"""PyTorch reference of PromptPick's PPO minibatch loss, written independently of the Rust code.

Usage: ppo_loss_reference.py DIR. Reads DIR/weights.safetensors (the actor-critic, as the Rust side
saves it), DIR/batch.safetensors (one minibatch) and DIR/config.json (PPO and model settings);
writes DIR/reference.safetensors with the loss terms, the KL and `grad.<name>` for every parameter.
"""
import json
import math
import sys

import torch
import torch.nn.functional as F
from safetensors.torch import load_file, save_file

STD_EPS = 1e-2  # added to the normaliser std (see common/src/models/normalizer.rs)


def normalize(x, stats, prefix, clip=None):
    z = (x - stats[prefix + ".mean"]) / (stats[prefix + ".var"].sqrt() + STD_EPS)
    return z.clamp(-clip, clip) if clip is not None else z


def mlp(p, prefix, x):
    i = 0
    while f"{prefix}.{i}.weight" in p:
        x = F.linear(x, p[f"{prefix}.{i}.weight"], p[f"{prefix}.{i}.bias"])
        if f"{prefix}.{i + 2}.weight" in p:
            x = F.elu(x)
        i += 2
    return x


def lstm(p, prefix, x, h, c, starts):
    cell = torch.nn.LSTMCell(x.shape[-1], h.shape[-1])
    outs = []
    for t in range(x.shape[0]):
        keep = (1.0 - starts[t]).unsqueeze(-1)
        h, c = h * keep, c * keep
        h, c = torch.func.functional_call(
            cell,
            {
                "weight_ih": p[f"{prefix}.weight_ih_l0"],
                "weight_hh": p[f"{prefix}.weight_hh_l0"],
                "bias_ih": p[f"{prefix}.bias_ih_l0"],
                "bias_hh": p[f"{prefix}.bias_hh_l0"],
            },
            (x[t], (h, c)),
        )
        outs.append(h)
    return torch.stack(outs)


def main(d):
    w = load_file(f"{d}/weights.safetensors")
    b = load_file(f"{d}/batch.safetensors")
    cfg = json.load(open(f"{d}/config.json"))
    model, ppo = cfg["model"], cfg["ppo"]
    stats = {k: v for k, v in w.items() if k.startswith(("obs_norm.", "value_norm."))}
    p = {k: v.clone().requires_grad_(True) for k, v in w.items() if k not in stats}

    x = normalize(b["obs"], stats, "obs_norm", model["obs_clip"]) if model["normalize_obs"] else b["obs"]
    if model["kind"] == "lstm":
        xa = lstm(p, "memory_a", x, b["h0"][0], b["c0"][0], b["episode_starts"])
        xc = lstm(p, "memory_c", x, b["h0"][1], b["c0"][1], b["episode_starts"])
    else:
        xa = xc = x
    mean = mlp(p, "actor", xa)
    value = mlp(p, "critic", xc).squeeze(-1)
    log_std = p["log_std"]
    std = log_std.exp().expand_as(mean)
    dist = torch.distributions.Normal(mean, std)
    log_prob = dist.log_prob(b["actions"]).sum(-1)
    entropy = dist.entropy().sum(-1)

    old = torch.distributions.Normal(b["old_mean"], b["old_std"])
    kl = torch.distributions.kl_divergence(old, torch.distributions.Normal(mean.detach(), std.detach())).sum(-1).mean()

    adv = b["advantages"]
    if ppo["normalize_advantage_per_minibatch"]:
        adv = (adv - adv.mean()) / (adv.std() + 1e-8)
    returns, old_values = b["returns"], b["old_values"]
    if model["normalize_value"]:
        returns = normalize(returns.unsqueeze(-1), stats, "value_norm").squeeze(-1)
        old_values = normalize(old_values.unsqueeze(-1), stats, "value_norm").squeeze(-1)

    eps = ppo["clip_param"]
    ratio = torch.exp(log_prob - b["old_log_probs"])
    policy_loss = torch.max(-adv * ratio, -adv * ratio.clamp(1 - eps, 1 + eps)).mean()
    if ppo["clipped_value_loss"]:
        v_clip = old_values + (value - old_values).clamp(-eps, eps)
        value_loss = torch.max((value - returns) ** 2, (v_clip - returns) ** 2).mean()
    else:
        value_loss = ((value - returns) ** 2).mean()
    ent = entropy.mean()
    total = policy_loss + ppo["value_loss_coef"] * value_loss - ppo["entropy_coef"] * ent
    # Action-bounds loss on the Gaussian's mean beyond +-bounds_limit (rl_games' bound loss).
    lim = ppo["bounds_limit"]
    bounds = (torch.relu(mean - lim) ** 2 + torch.relu(-mean - lim) ** 2).sum(-1).mean()
    total = total + ppo["bounds_loss_coef"] * bounds
    total.backward()

    out = {
        "loss.total": total.detach().reshape(1),
        "loss.policy": policy_loss.detach().reshape(1),
        "loss.value": value_loss.detach().reshape(1),
        "loss.entropy": ent.detach().reshape(1),
        "kl": kl.reshape(1),
    }
    for k, v in p.items():
        out["grad." + k] = v.grad if v.grad is not None else torch.zeros_like(v)
    save_file({k: v.contiguous() for k, v in out.items()}, f"{d}/reference.safetensors")
    assert math.isfinite(total.item())


if __name__ == "__main__":
    torch.set_num_threads(1)
    main(sys.argv[1])
