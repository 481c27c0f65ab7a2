"""The DPPO/PPO update of ramm's navigation teacher, written in PyTorch, for a side-by-side
timing against `ramm bench update` (the same update in Rust over libtorch).

Same network as ramm's `nav-teacher-cpu` actor (conv 8·3×3 s1, conv 16·3×3 s2, fc 64, ELU;
normalised proprio; LSTM 128; MLP 128-64-8) and critic (the same encoder shape, MLP 256³,
200 quantiles), the same synthetic rollout shape (E envs × T steps, no dones, so each env is
one T-step trajectory), the same targets (GAE on distorted values, SR(λ) quantile targets, one
advantage normalisation) and the same update (5 epochs × 4 minibatches of whole trajectories,
clipped surrogate, quantile-L1 loss by sorting and prefix sums, entropy term, one global
gradient-norm clip, Adam). Prints the median seconds per update.
"""

import argparse
import math
import statistics
import time

import torch
from torch import nn

PROPRIO, SCAN, CRITIC_STATE, ACTIONS, HIDDEN = 47, 121, 46, 8, 128


class Encoder(nn.Module):
    def __init__(self):
        super().__init__()
        self.conv0 = nn.Conv2d(1, 8, 3, 1)
        self.conv1 = nn.Conv2d(8, 16, 3, 2)
        self.fc = nn.Linear(16 * 4 * 4, 64)

    def forward(self, scan):
        x = scan.reshape(-1, 1, 11, 11)
        x = nn.functional.elu(self.conv0(x))
        x = nn.functional.elu(self.conv1(x))
        return nn.functional.elu(self.fc(x.flatten(1)))


class Actor(nn.Module):
    def __init__(self):
        super().__init__()
        self.encoder = Encoder()
        self.lstm = nn.LSTM(64 + PROPRIO, HIDDEN)
        self.mlp = nn.Sequential(nn.ELU(), nn.Linear(HIDDEN, 128), nn.ELU(), nn.Linear(128, 64),
                                 nn.ELU(), nn.Linear(64, ACTIONS))
        self.log_std = nn.Parameter(torch.zeros(ACTIONS))
        self.register_buffer("mean", torch.zeros(PROPRIO))
        self.register_buffer("std", torch.ones(PROPRIO))

    def forward(self, obs, h0, c0):  # obs [L, n, 168]
        l, n, d = obs.shape
        flat = obs.reshape(l * n, d)
        p = (flat[:, :PROPRIO] - self.mean) / (self.std + 1e-2)
        x = torch.cat([self.encoder(flat[:, PROPRIO:]), p], 1).reshape(l, n, -1)
        h, _ = self.lstm(x, (h0, c0))
        return self.mlp(h)


class Critic(nn.Module):
    def __init__(self, outputs):
        super().__init__()
        self.encoder = Encoder()
        self.mlp = nn.Sequential(nn.Linear(64 + CRITIC_STATE, 256), nn.ELU(), nn.Linear(256, 256),
                                 nn.ELU(), nn.Linear(256, 256), nn.ELU(), nn.Linear(256, outputs))
        self.register_buffer("mean", torch.zeros(CRITIC_STATE))
        self.register_buffer("std", torch.ones(CRITIC_STATE))

    def forward(self, obs):
        s = (obs[:, :CRITIC_STATE] - self.mean) / (self.std + 1e-2)
        return self.mlp(torch.cat([self.encoder(obs[:, CRITIC_STATE:]), s], 1))


def quantile_l1_sorted(pred, sorted_t, prefix):
    b, n = pred.shape
    k = torch.searchsorted(sorted_t, pred.detach().contiguous(), side="left")
    below = prefix.gather(1, k)
    total = prefix[:, n:n + 1]
    kf = k.float()
    tau = (torch.arange(n, dtype=torch.float32) * 2 + 1) / (2 * n)
    l = tau * (total - below - (n - kf) * pred) + (1 - tau) * (kf * pred - below)
    return l.sum() / (b * n * n)


def wang_weights(betas, n):
    normal = torch.distributions.Normal(0.0, 1.0)
    tau = torch.arange(n + 1, dtype=torch.float64) / n
    g = normal.cdf(normal.icdf(tau)[None, :] + betas[:, None].double())
    return (g[:, 1:] - g[:, :-1]).float()


def targets(rew, values, quants, last_q, last_v, gamma, lam, sr_lam):
    t_len, e = rew.shape
    adv = torch.zeros_like(rew)
    nxt = torch.zeros(e)
    for t in reversed(range(t_len)):
        v_next = values[t + 1] if t + 1 < t_len else last_v
        delta = rew[t] + gamma * v_next - values[t]
        nxt = delta + gamma * lam * nxt
        adv[t] = nxt
    z = last_q.clone()
    tgt = torch.empty_like(quants)
    for t in reversed(range(t_len)):
        tgt[t] = rew[t][:, None] + gamma * z
        keep = torch.rand_like(z) < sr_lam
        z = torch.where(keep, tgt[t], quants[t])
    adv = (adv - adv.mean()) / (adv.std() + 1e-8)
    return adv, tgt


def update(actor, critic, opt, ro, args, gen):
    t_len, e = args.steps, args.envs
    # The bootstrap value of the last state, V_β with each env's β (as ramm's update computes it).
    last_v = (ro["last_q"].sort(-1)[0] * wang_weights(ro["betas"], args.quantiles)).sum(-1)
    adv, tgt = targets(ro["rew"], ro["values"], ro["quants"], ro["last_q"], last_v,
                       0.99, 0.95, 0.95)
    tgt_flat = tgt.reshape(t_len * e, -1)
    sorted_t, _ = tgt_flat.sort(-1)
    prefix = torch.cat([torch.zeros(t_len * e, 1), sorted_t.cumsum(-1)], 1)
    old_sigma = actor.log_std.clamp(-20, 4).exp().detach()
    per = e // args.minibatches
    for _ in range(args.epochs):
        order = torch.randperm(e, generator=gen)
        for m in range(args.minibatches):
            envs = order[m * per:(m + 1) * per]
            x = ro["obs"][:, envs]
            h0 = torch.zeros(1, len(envs), HIDDEN)
            mu = actor(x, h0, h0.clone()).reshape(-1, ACTIONS)
            idx = (torch.arange(t_len)[:, None] * e + envs[None, :]).reshape(-1)
            log_std = actor.log_std.clamp(-20, 4)
            sigma = log_std.exp()
            with torch.no_grad():
                old_mu = ro["mus"].reshape(-1, ACTIONS)[idx]
                kl = (torch.log(sigma / old_sigma + 1e-5)
                      + (old_sigma ** 2 + (old_mu - mu) ** 2) / (2 * sigma ** 2) - 0.5).sum(-1).mean()
            a = ro["actions"].reshape(-1, ACTIONS)[idx]
            logp = (-0.5 * ((a - mu) / sigma) ** 2 - log_std - 0.5 * math.log(2 * math.pi)).sum(-1)
            ratio = torch.exp(logp - ro["logp"].reshape(-1)[idx])
            adv_mb = adv.reshape(-1)[idx]
            surr = torch.max(-adv_mb * ratio, -adv_mb * ratio.clamp(0.8, 1.2)).mean()
            q = critic(ro["cobs"].reshape(t_len * e, -1)[idx])
            vloss = quantile_l1_sorted(q, sorted_t[idx], prefix[idx])
            ent = (log_std + 0.5 + 0.5 * math.log(2 * math.pi)).sum()
            loss = surr + 0.9 * vloss - (-1e-3) * ent
            opt.zero_grad()
            loss.backward()
            nn.utils.clip_grad_norm_(list(actor.parameters()) + list(critic.parameters()), 1.0)
            opt.step()
            stats_kl = kl.item()
    return stats_kl


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--envs", type=int, default=256)
    ap.add_argument("--steps", type=int, default=96)
    ap.add_argument("--epochs", type=int, default=5)
    ap.add_argument("--minibatches", type=int, default=4)
    ap.add_argument("--quantiles", type=int, default=200)
    ap.add_argument("--repeats", type=int, default=4)
    ap.add_argument("--threads", type=int, default=2)
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    torch.manual_seed(0)
    gen = torch.Generator().manual_seed(0)
    actor, critic = Actor(), Critic(args.quantiles)
    opt = torch.optim.Adam(list(actor.parameters()) + list(critic.parameters()), lr=1e-3)
    t, e, n = args.steps, args.envs, args.quantiles
    u = lambda *s: torch.rand(*s) * 2 - 1
    ro = dict(obs=u(t, e, PROPRIO + SCAN), cobs=u(t, e, CRITIC_STATE + SCAN), actions=u(t, e, ACTIONS),
              mus=u(t, e, ACTIONS) * 0.1, logp=u(t, e) - 8.0, rew=u(t, e), values=u(t, e),
              quants=u(t, e, n), last_q=u(e, n), betas=u(e))
    times = []
    for k in range(args.repeats + 1):
        t0 = time.perf_counter()
        update(actor, critic, opt, ro, args, gen)
        if k > 0:
            times.append(time.perf_counter() - t0)
    med = statistics.median(times)
    print(f"PyTorch {torch.__version__} dppo-wang: {e} envs × {t} steps, {args.epochs} epochs × "
          f"{args.minibatches} minibatches, {args.threads} threads: median {med:.3f} s per update "
          f"({e * t * args.epochs / med:.0f} sample-passes/s), runs {[round(x, 3) for x in times]}")


if __name__ == "__main__":
    main()
