"""How much of a critic step is autograd? (run by hand, one process, ratios within one run)

    OMP_NUM_THREADS=1 .venv/bin/python bench/bench_mlp_backward.py [--batch 256] [--rounds 5]

One squared-error step's forward and backward through the critic's MLP (31 -> 256 x 3 -> 1,
push's s|g plus the action), three ways, float32, interleaved in rounds:
- autograd: `nn.Sequential` forward, `loss.backward()` (what dgail's eager update does);
- by hand: the same arithmetic written out (addmm + relu forward; the weight, bias and input
  gradients as explicit matrix products into preallocated buffers; no graph);
- matrix products only: the same 10 products (4 forward, 3 input-gradient, 4 weight-gradient,
  less the first layer's input gradient) and nothing else, the floor of any implementation.
The ratios say how much a hand-fused update could gain over autograd at this size. The by-hand
gradients are checked against autograd's before timing.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import torch

from dgail.nets import mlp


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--batch", type=int, default=256)
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--reps", type=int, default=200)
    args = parser.parse_args()
    torch.manual_seed(0)
    b = args.batch
    net = mlp(31, 1)
    x, y = torch.randn(b, 31), torch.randn(b)
    linears = [net[i] for i in range(0, len(net), 2)]
    weights = [layer.weight.detach() for layer in linears]
    biases = [layer.bias.detach() for layer in linears]
    grad_w = [torch.empty_like(w) for w in weights]
    grad_b = [torch.empty_like(v) for v in biases]

    def autograd_step():
        net.zero_grad(set_to_none=True)
        ((net(x).squeeze(-1) - y) ** 2).mean().backward()

    def by_hand_step():
        hidden = [x]
        for w, v in zip(weights[:-1], biases[:-1]):
            hidden.append(torch.addmm(v, hidden[-1], w.t()).relu_())
        q = torch.addmm(biases[-1], hidden[-1], weights[-1].t()).squeeze(-1)
        g = ((q - y) * (2.0 / b)).unsqueeze(-1)
        for i in reversed(range(len(weights))):
            torch.mm(g.t(), hidden[i], out=grad_w[i])
            torch.sum(g, 0, out=grad_b[i])
            if i > 0:
                g = torch.mm(g, weights[i]).mul_(hidden[i] > 0)

    acts = [torch.randn(b, w.shape[1]) for w in weights]
    outs = [torch.randn(b, w.shape[0]) for w in weights]

    def products_only():
        for i, w in enumerate(weights):
            torch.mm(acts[i], w.t())
            torch.mm(outs[i].t(), acts[i])
            if i > 0:
                torch.mm(outs[i], w)

    autograd_step()
    by_hand_step()
    for layer, gw, gb in zip(linears, grad_w, grad_b):
        assert torch.allclose(layer.weight.grad, gw, atol=1e-5), "by-hand weight gradient differs"
        assert torch.allclose(layer.bias.grad, gb, atol=1e-5), "by-hand bias gradient differs"

    kinds = {"autograd": autograd_step, "by hand": by_hand_step, "products only": products_only}
    times = {k: [] for k in kinds}
    for f in kinds.values():
        for _ in range(20):
            f()
    for _ in range(args.rounds):
        for kind, f in kinds.items():
            start = time.perf_counter()
            for _ in range(args.reps):
                f()
            times[kind].append((time.perf_counter() - start) / args.reps * 1e3)
    floor = min(times["products only"])
    print(f"critic MLP forward + backward, batch {b}, {torch.get_num_threads()} thread(s), "
          f"best of {args.rounds} rounds x {args.reps}")
    for kind, t in times.items():
        print(f"  {kind:14s} {min(t):6.3f} ms (median {np.median(t):6.3f})   "
              f"/ products only = {min(t) / floor:.2f}x   autograd / this = "
              f"{min(times['autograd']) / min(t):.2f}x")


if __name__ == "__main__":
    main()
