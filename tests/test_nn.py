import numpy as np
import pytest

from replearn.errors import ReplearnError
from replearn.nn import TRAINERS, Network, TrainReport, train
from replearn.nn.modified import _rls_block, _solve_spd

METHODS = sorted(TRAINERS)


def arm_like(n: int = 400, seed: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """Torques of a two-link arm (point masses) from (q, q', q''): a smooth 6 -> 2 map."""
    rng = np.random.default_rng(seed)
    X = rng.uniform(-1.0, 1.0, size=(n, 6)) * np.array([np.pi, np.pi, 2.0, 2.0, 5.0, 5.0])
    q1, q2, d1, d2, a1, a2 = X.T
    m1, m2, ln, g = 2.0, 2.5, 0.6, 9.81
    h = m2 * ln * ln * np.sin(q2)
    m11 = (m1 + 2 * m2) * ln * ln + 2 * m2 * ln * ln * np.cos(q2)
    m12 = m2 * ln * ln * (1 + np.cos(q2))
    g1 = (m1 + m2) * g * ln * np.cos(q1) + m2 * g * ln * np.cos(q1 + q2)
    t1 = m11 * a1 + m12 * a2 - h * (2 * d1 * d2 + d2 * d2) + g1
    t2 = m12 * a1 + m2 * ln * ln * a2 + h * d1 * d1 + m2 * g * ln * np.cos(q1 + q2)
    return X, np.column_stack([t1, t2])


# Fast settings per trainer for the small problem; the defaults are meant for ~2000 samples.
FAST = {
    "modified": dict(epochs=60, batch_size=20),
    "backprop": dict(epochs=60),
    "momentum": dict(epochs=60),
}


def test_gradient_matches_finite_differences():
    rng = np.random.default_rng(42)
    net = Network((3, 5, 4, 2), seed=7)
    X, Y = rng.normal(size=(20, 3)), rng.normal(size=(20, 2))
    net.fit_scaling(X, Y)
    Xs, Ys = net.scale_inputs(X), net.scale_targets(Y)

    def cost() -> float:
        E = Ys - net.forward_scaled(Xs)[-1]
        return float(np.sum(E * E))

    outs = net.forward_scaled(Xs)
    grads = net.gradient_scaled(outs, Ys - outs[-1])
    step = 1e-6
    for W, G in zip(net.weights, grads, strict=True):
        assert G.shape == W.shape
        fd = np.empty_like(W)
        for idx in np.ndindex(W.shape):
            keep = W[idx]
            W[idx] = keep + step
            up = cost()
            W[idx] = keep - step
            down = cost()
            W[idx] = keep
            fd[idx] = (up - down) / (2 * step)
        np.testing.assert_allclose(G, fd, rtol=1e-6, atol=1e-8)


def test_forward_shapes_and_predict_units():
    X, Y = arm_like(50)
    net = Network((6, 7, 8, 2))
    net.fit_scaling(X, Y)
    outs = net.forward(X)
    assert [o.shape for o in outs] == [(50, 6), (50, 7), (50, 8), (50, 2)]
    assert all(((o > 0) & (o < 1)).all() for o in outs[1:-1])  # sigmoid hidden layers
    np.testing.assert_allclose(net.predict(X), outs[-1] * net.y_scale + net.y_mean)
    assert [w.shape for w in net.weights] == [(7, 7), (8, 8), (9, 2)]  # bias in the last row


def test_initial_weights_are_determined_by_the_seed():
    a, b, c = (
        Network((6, 25, 35, 2), seed=3),
        Network((6, 25, 35, 2), seed=3),
        Network((6, 25, 35, 2), seed=4),
    )
    for wa, wb in zip(a.weights, b.weights, strict=True):
        np.testing.assert_array_equal(wa, wb)
    assert not np.array_equal(a.weights[0], c.weights[0])


@pytest.mark.parametrize("method", METHODS)
def test_training_is_deterministic(method):
    X, Y = arm_like(100)
    nets = [Network((6, 6, 2), seed=1) for _ in range(2)]
    reports = [train(net, X, Y, method=method, epochs=3, seed=5) for net in nets]
    assert reports[0].history == reports[1].history
    np.testing.assert_array_equal(nets[0].predict(X), nets[1].predict(X))


def test_copy_is_independent():
    X, Y = arm_like(50)
    net = Network((6, 4, 2))
    train(net, X, Y, epochs=1)
    twin = net.copy()
    twin.weights[0][0, 0] += 1.0
    twin.x_mean[0] += 1.0
    assert net.weights[0][0, 0] != twin.weights[0][0, 0]
    assert net.x_mean[0] != twin.x_mean[0]


@pytest.mark.parametrize("method", METHODS)
def test_each_trainer_fits_a_smooth_arm_like_map(method):
    X, Y = arm_like(400)
    net = Network((6, 12, 12, 2), seed=0)
    net.fit_scaling(X, Y)
    untrained = net.normalised_mse(X, Y)
    report = train(net, X, Y, method=method, **FAST[method])
    assert untrained > 0.5
    assert report.initial_mse == pytest.approx(untrained)
    assert report.final_mse < 0.1, report  # measured: 0.04-0.06
    assert net.normalised_mse(X, Y) == pytest.approx(report.final_mse)
    Xt, Yt = arm_like(400, seed=2)
    assert net.normalised_mse(Xt, Yt) < 0.15  # it learnt the map, not only the samples


def test_target_mse_stops_early():
    X, Y = arm_like(400)
    report = train(Network((6, 12, 12, 2)), X, Y, epochs=200, target_mse=0.2, batch_size=20)
    assert report.reached_target
    assert report.final_mse <= 0.2
    assert report.epochs == len(report.history) < 200
    assert isinstance(report, TrainReport) and "modified" in str(report)


def _teacher_and_student(seed: int = 3):
    """A target exactly linear in the student's last hidden layer (bias included)."""
    X = np.random.default_rng(seed).normal(size=(300, 4)) * [1.0, 10.0, 0.1, 3.0]
    student = Network((4, 9, 7, 3), seed=seed)
    teacher = student.copy()
    teacher.weights[-1] = np.random.default_rng(seed + 1).normal(size=(8, 3)) * 5
    teacher.fit_scaling(X, np.zeros((len(X), 3)))  # outputs unscaled: Y = [h, 1] @ W
    return X, teacher.predict(X), student


def test_rls_output_layer_is_exact_on_a_linear_problem():
    X, Y, student = _teacher_and_student()
    hidden = [w.copy() for w in student.weights[:-1]]
    report = train(student, X, Y, alpha=0.0, mu=1.0, gamma=1e6, epochs=2)
    assert report.final_mse < 1e-20, report
    for before, after in zip(hidden, student.weights[:-1], strict=True):
        np.testing.assert_array_equal(before, after)  # alpha = 0 leaves hidden layers alone


def test_block_rls_equals_the_per_sample_recursion_7_25():
    X, Y, net = _teacher_and_student()
    Y = Y + np.random.default_rng(0).normal(size=Y.shape)  # not exactly linear
    net.fit_scaling(X, Y)
    H = np.column_stack([net.forward(X)[-2], np.ones(len(X))])
    Ys = net.scale_targets(Y)
    mu, gamma = 0.97, 30.0
    W0 = net.weights[-1].copy()
    # (7.25) literally, one sample at a time, from (7.26).
    P, W = gamma**2 * np.eye(H.shape[1]), W0.copy()
    for h, y in zip(H, Ys, strict=True):
        K = P @ h / (h @ P @ h + mu)
        W = W + np.outer(K, y - h @ W)
        P = (P - np.outer(K, h @ P)) / mu
    trained = net.copy()
    train(trained, X, Y, alpha=0.0, mu=mu, gamma=gamma, epochs=1, batch_size=7, shuffle=False)
    np.testing.assert_allclose(trained.weights[-1], W, rtol=1e-8, atol=1e-10)
    # and the information-form helpers agree with it on their own
    R = np.eye(H.shape[1]) / gamma**2
    R, r = _rls_block(R, R @ W0, H, Ys, mu)
    np.testing.assert_allclose(_solve_spd(R, r), W, rtol=1e-8, atol=1e-10)


def test_training_does_not_depend_on_input_or_target_units():
    X, Y = arm_like(300)
    a, b = Network((6, 10, 2), seed=2), Network((6, 10, 2), seed=2)
    train(a, X, Y, epochs=10, batch_size=20)
    train(b, 1000.0 * X, 0.001 * Y, epochs=10, batch_size=20)
    np.testing.assert_allclose(1000.0 * b.predict(1000.0 * X), a.predict(X), rtol=1e-6, atol=1e-6)


def test_warm_start_keeps_scaling_and_continues():
    X, Y = arm_like(300)
    net = Network((6, 10, 2))
    first = train(net, X, Y, epochs=5, batch_size=20)
    scale = (net.x_mean.copy(), net.y_scale.copy())
    X2, Y2 = arm_like(300, seed=9)
    second = train(net, X2, 2.0 * Y2, epochs=1, batch_size=20)
    np.testing.assert_array_equal(net.x_mean, scale[0])
    np.testing.assert_array_equal(net.y_scale, scale[1])
    assert second.initial_mse != pytest.approx(first.final_mse)  # new data, same network
    third = train(net, X2, 2.0 * Y2, epochs=1, refit_scaling=True)
    assert not np.array_equal(net.y_scale, scale[1])
    assert third.epochs == 1
    done = train(net, X, Y, epochs=5, target_mse=1e9)
    assert done.epochs == 0 and done.reached_target


@pytest.mark.parametrize(
    ("X", "Y", "words"),
    [
        (np.zeros((10, 5)), np.zeros((10, 2)), "(N, 6)"),
        (np.zeros(10), np.zeros((10, 2)), "(N, 6)"),
        (np.zeros((10, 6)), np.zeros((9, 2)), "9"),
        (np.zeros((10, 6)), np.zeros((10, 3)), "(N, 2)"),
        (np.zeros((0, 6)), np.zeros((0, 2)), "no rows"),
        (np.full((10, 6), np.nan), np.zeros((10, 2)), "NaN"),
        (np.zeros((10, 6)), np.array([[np.inf, 0.0]] * 10), "NaN or infinite"),
        ([["a"] * 6] * 10, np.zeros((10, 2)), "numeric"),
    ],
)
@pytest.mark.parametrize("method", METHODS)
def test_bad_data_is_refused(method, X, Y, words):
    net = Network((6, 4, 2))
    with pytest.raises(ReplearnError) as err:
        train(net, X, Y, method=method, epochs=1)
    assert words in str(err.value)
    assert not net.is_scaled  # nothing was fitted from the bad data


def test_bad_network_and_parameters_are_refused():
    X, Y = arm_like(20)
    for sizes in [(6,), (6, 0, 2), ("a", 2)]:
        with pytest.raises(ReplearnError, match="sizes"):
            Network(sizes)
    with pytest.raises(ReplearnError, match="not been trained"):
        Network((6, 2)).predict(X)
    with pytest.raises(ReplearnError, match="'modified', 'backprop', 'momentum'|known"):
        train(Network((6, 2)), X, Y, method="adam")
    bad = [
        ("modified", dict(mu=1.5)),
        ("modified", dict(gamma=0.0)),
        ("modified", dict(batch_size=0)),
        ("modified", dict(alpha=-1.0)),
        ("backprop", dict(eta=0.0)),
        ("momentum", dict(alpha=1.0)),
        ("modified", dict(epochs=0)),
        ("modified", dict(target_mse=-1.0)),
    ]
    for method, kw in bad:
        with pytest.raises(ReplearnError):
            train(Network((6, 3, 2)), X, Y, method=method, **kw)


def test_divergence_raises_and_restores_weights():
    X, Y = arm_like(100)
    net = Network((6, 8, 2))
    train(net, X, Y, epochs=1)
    before = [w.copy() for w in net.weights]
    with pytest.raises(ReplearnError, match="diverged"):
        train(net, X, Y, method="backprop", eta=1e4, epochs=5)
    for w0, w1 in zip(before, net.weights, strict=True):
        np.testing.assert_array_equal(w0, w1)
    fresh = Network((6, 8, 2))
    with pytest.raises(ReplearnError, match="diverged"):
        train(fresh, X, Y, method="backprop", eta=1e4, epochs=5)
    assert not fresh.is_scaled  # the scaling fitted by the failed call is undone too
