"""Textbook fuzzy ART: tdfalcon.FusionART (one channel, match_tracking=False) against
AdaptiveResonanceLib's FuzzyART (`pip install artlib`), on 2000 complement-coded points in
[0, 1]^4, continuous and on a 1/8 grid, six settings each; also with match tracking on.
Run: python scripts/fuzzy_art_vs_artlib.py (with tdfalcon and artlib installed)."""
import numpy as np
import tdfalcon
from artlib import FuzzyART

rng = np.random.default_rng(0)
results = []
for grid in (None, 8):
    X = rng.random((2000, 4))
    if grid:
        X = np.round(X * grid) / grid
    for rho, alpha, beta in [(0.5, 0.001, 1.0), (0.7, 0.01, 1.0), (0.8, 0.1, 1.0),
                             (0.9, 0.001, 1.0), (0.6, 0.01, 0.5), (0.75, 0.1, 0.3)]:
        ref = FuzzyART(rho=rho, alpha=alpha, beta=beta)
        cc = ref.prepare_data(X).astype(np.float32)
        ref.fit(cc.astype(np.float64))
        ref_labels = np.asarray(ref.labels_)
        net = tdfalcon.FusionART(widths=[8], alpha=alpha, beta=beta, vigilance=[rho])
        ours = np.asarray(net.learn([cc], match_tracking=False))
        same = int((ours == ref_labels).sum())
        # And with match tracking (the default, FALCON's): what the issue saw.
        mt = tdfalcon.FusionART(widths=[8], alpha=alpha, beta=beta, vigilance=[rho])
        ours_mt = np.asarray(mt.learn([cc]))
        results.append((grid, rho, alpha, beta, same, len(ref.W), net.node_count,
                        int((ours_mt == ref_labels).sum())))
print("grid rho alpha beta | same labels (MT off) | artlib nodes ours | same labels (MT on)")
for r in results:
    print(r)
