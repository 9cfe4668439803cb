"""The exact tabular model of Sections 3.1 and 3.2 of the ReST paper.

The paper argues with a 2x2 grid world (states 0 1 / 2 3, start 0, horizon 2, N = 2 skills whose
first rollouts are {0,2,3} and {0,1,3}) that parallel skill training with a perfect discriminator
ends with {0,2,2} and {0,1,1}, leaving state 3 unvisited (Sec. 3.1), while recurrent training with a
perfect RND ends with {0,2,2} and {0,1,3}, covering every state (Sec. 3.2). This file replays that
argument exactly, in the order the paper makes it: the world, the perfect discriminator, the perfect
RND, the two training paradigms, the printed result. Every best response is computed by enumerating
all legal paths, so nothing here is learnt or approximated. After the argument come the same world as
a gymnasium environment (GridWorld2x2-v0 and GridWorld-v0, registered on import, for rest.py) and the
command line.

    python gridworld.py            # the paper's example as a table, round by round
    python gridworld.py --json     # the same results as one JSON object

Modelling choices (the paper leaves these open; each is the reading that reproduces its example):
1. A path is the horizon+1 states of a rollout, start included: the paper's {0,2,3} is start 0 plus
   two moves. Rewards are paid for NEXT states only (s_1..s_H), so a return is sum_t reward[s_t],
   t = 1..H, undiscounted.
2. "Visited" means every state of the path, the start included. For the discriminator that is what
   it is trained on; for the RND it is what Eq. 8 needs to reproduce Sec. 3.2 (excluding the start
   would make staying at 0 pay r, and skill 1 would end on {0,0,0}, not {0,2,2}).
3. The perfect discriminator is the exact posterior of the last round's visitation, repeats counted:
   q(z|s) = count_z(s) / sum_k count_k(s) (uniform p(z); every path has the same length, so counts
   are proportional to p(s|z)). A state no skill visited gets q(z|s) = p(z), i.e. reward 0. A state
   visited only by other skills gets q = 0, reward -inf, exactly as Eq. 3 says; staying at the start
   always has a finite return, so a best response never has to choose between infinities.
4. A best response is exact; a tie keeps the incumbent path (why skill 2 stays on {0,1,3} in
   Sec. 3.2); among other tied paths the lexicographically smallest wins. Returns within 1e-12
   (relative or absolute) count as tied, so floating-point noise cannot break a tie.
5. Parallel training: every skill best-responds at once to the discriminator of the previous round.
   ReST: skills best-respond one after another (skill 1..N), each skill's RND refit to its new path
   before the next skill moves (Algorithm 1 with a perfect learner). Either paradigm stops at a
   fixed point (a round in which no skill changes), at a cycle (a set of paths seen at the end of an
   earlier round) or after max_rounds; the result says which.
6. Actions are stay, up, down, left, right; a move off the grid or through a wall stays put. The
   paper's "go to an adjacent state or stay" is the same set on the 2x2 grid.

Bounds (exact enumeration is for small worlds): a world has at most MAX_STATES = 1,024 states
(rows * cols); its exact model at most MAX_PATHS = 1,000,000 legal paths of at most MAX_HORIZON = 100
moves; alpha and r lie in (0, MAX_ALPHA_OR_R = 1e150], so that every return is finite; max_rounds >= 1.
Outside them GridWorld, train_parallel and train_rest raise ValueError before any path is listed, and
the command line prints that message as one line naming the flag (exit status 2).
"""

import argparse
import json
import sys
from dataclasses import dataclass, field
from functools import cached_property

import code_paths  # noqa: F401  (before numpy: its kernels fixed, as rest.py's)
import gymnasium as gym
import numpy as np
from gymnasium import spaces

PAPER_INIT = ((0, 2, 3), (0, 1, 3))  # the first rollouts of Sec. 3.1, Figure 2a
MOVES = ((0, 0), (-1, 0), (1, 0), (0, -1), (0, 1))  # (d_row, d_col) of stay, up, down, left, right
TIE_TOLERANCE = 1e-12
MAX_STATES = 1_024  # rows * cols: every reward table has a column per state, 8 characters each when printed
MAX_PATHS = 1_000_000  # best responses list every legal path: [MAX_PATHS, horizon+1] int64 at most
MAX_HORIZON = 100  # a world whose start can move has >= 2^horizon paths; this bounds the walled-in ones
MAX_ALPHA_OR_R = 1e150  # so that a return, up to MAX_HORIZON times alpha * r, stays finite


# ---------------------------------------------------------------------------------------------------
# The world: a grid, its moves, and its paths
# ---------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class GridWorld:
    """A rows x cols grid, states numbered row-major (state = row * cols + col).

    The defaults are the paper's 2x2 world. `walls` is a set of unordered pairs of neighbouring
    states that no move can cross.
    """

    rows: int = 2
    cols: int = 2
    start: int = 0
    horizon: int = 2
    walls: frozenset = field(default_factory=frozenset)

    def __post_init__(self):
        if self.rows < 1 or self.cols < 1:
            raise ValueError(f"the grid must have at least one row and one column, got {self.rows}x{self.cols}")
        if self.n_states > MAX_STATES:
            raise ValueError(f"a {self.rows}x{self.cols} grid has {self.n_states:,} states; exact tables take "
                             f"at most MAX_STATES = {MAX_STATES:,} (rows * cols)")
        if not 0 <= self.start < self.n_states:
            raise ValueError(f"start state {self.start} is out of range 0..{self.n_states - 1}")
        if self.horizon < 1:
            raise ValueError(f"the horizon must be at least 1 move, got {self.horizon}")
        walls = set()
        for a, b in self.walls:
            a, b = int(a), int(b)
            if not (0 <= a < self.n_states and 0 <= b < self.n_states):
                raise ValueError(f"wall {a}-{b} names a state out of range 0..{self.n_states - 1}")
            if abs(a // self.cols - b // self.cols) + abs(a % self.cols - b % self.cols) != 1:
                raise ValueError(f"wall {a}-{b} is not between two neighbouring cells")
            walls.add((min(a, b), max(a, b)))
        object.__setattr__(self, "walls", frozenset(walls))  # one spelling per wall: (low, high)

    @property
    def n_states(self) -> int:
        return self.rows * self.cols

    def move(self, state: int, action: int) -> int:
        """The physics: the state one `action` (index into MOVES) leads to; off-grid or into a wall, stay."""
        row, col = divmod(state, self.cols)
        row, col = row + MOVES[action][0], col + MOVES[action][1]
        if not (0 <= row < self.rows and 0 <= col < self.cols):
            return state
        arrival = row * self.cols + col
        return state if (min(state, arrival), max(state, arrival)) in self.walls else arrival

    def neighbours(self, state: int) -> tuple:
        """The states one step can reach, `state` itself (stay) included, in ascending order."""
        return tuple(sorted({self.move(state, action) for action in range(len(MOVES))}))

    def path_problem(self, path) -> str:
        """What is wrong with `path` as a rollout (horizon+1 states from the start, each one step from
        the one before), or "" if nothing is."""
        if len(path) != self.horizon + 1:
            return f"has {len(path)} states; horizon {self.horizon} needs {self.horizon + 1}"
        if bad := [s for s in path if not 0 <= s < self.n_states]:
            return f"has state {bad[0]}, out of range 0..{self.n_states - 1}"
        if path[0] != self.start:
            return f"does not begin at the start state {self.start}"
        for a, b in zip(path, path[1:]):
            if b not in self.neighbours(a):
                return f"moves {a}->{b}, which is not a legal move"
        return ""

    def is_legal(self, path) -> bool:
        return not self.path_problem(path)

    @cached_property
    def num_paths(self) -> int:
        """How many legal paths there are, counted without listing them: how many end at each state,
        move by move. Raises ValueError past MAX_PATHS or MAX_HORIZON, before any memory is spent."""
        if self.horizon > MAX_HORIZON:
            raise ValueError(f"horizon {self.horizon} is over MAX_HORIZON = {MAX_HORIZON} moves; exact enumeration "
                             f"lists every path, so it takes 1..{MAX_HORIZON}")
        ending = {self.start: 1}  # state -> how many paths of the moves so far end there
        for moves in range(1, self.horizon + 1):
            following = {}
            for state, count in ending.items():
                for n in self.neighbours(state):
                    following[n] = following.get(n, 0) + count
            ending = following
            if sum(ending.values()) > MAX_PATHS:  # a path can always stay, so the count never falls again
                raise ValueError(f"a {self.rows}x{self.cols} world with horizon {self.horizon} has over "
                                 f"{MAX_PATHS:,} legal paths (MAX_PATHS); exact enumeration takes horizon "
                                 f"1..{moves - 1} here")
        return sum(ending.values())

    @cached_property
    def legal_paths(self) -> np.ndarray:
        """Every legal path, one per row [num_paths, horizon+1], in lexicographic order.

        Extending paths in order with ascending neighbours keeps the rows sorted, which is what
        makes "the first tied path" the lexicographically smallest one in best_response.
        """
        num_paths = self.num_paths  # counted first: a world with too many paths fails here, before listing them
        paths = [(self.start,)]
        for _ in range(self.horizon):
            paths = [path + (n,) for path in paths for n in self.neighbours(path[-1])]
        return np.array(paths, dtype=np.int64).reshape(num_paths, self.horizon + 1)


def check_paths(world: GridWorld, paths) -> tuple:
    """Validate a set of skills' paths; return them as a tuple of tuples or raise ValueError naming the problem."""
    paths = tuple(tuple(int(s) for s in path) for path in paths)
    if len(paths) < 2:
        raise ValueError(f"need at least 2 skills, got {len(paths)}")
    for skill, path in enumerate(paths, start=1):
        if problem := world.path_problem(path):
            raise ValueError(f"skill {skill}'s path {format_path(path)} {problem}")
    return paths


def coverage(world: GridWorld, paths) -> float:
    """State coverage: the share of states visited by at least one skill's path."""
    return len(set().union(*paths)) / world.n_states


def actions_to_path(world: GridWorld, actions) -> tuple:
    """The path a sequence of actions walks from the start."""
    path = [world.start]
    for action in actions:
        path.append(world.move(path[-1], int(action)))
    return tuple(path)


# ---------------------------------------------------------------------------------------------------
# The perfect discriminator (Sec. 3.1): q(z|s) = p(z|s)
# ---------------------------------------------------------------------------------------------------
def visitation_counts(world: GridWorld, paths) -> np.ndarray:
    """count[z, s]: how many times skill z's path is at state s, start and repeats included."""
    counts = np.zeros((len(paths), world.n_states))
    for skill, path in enumerate(paths):
        np.add.at(counts[skill], list(path), 1.0)
    return counts


def parallel_reward(world: GridWorld, paths) -> np.ndarray:
    """Eq. 3 with a perfect discriminator fit on `paths`: reward[z, s] = log q(z|s) - log p(z).

    q(z|s) = p(z|s) = count_z(s) / sum_k count_k(s) under uniform p(z) = 1/N; a state no skill
    visited gets q(z|s) = p(z), so reward 0; a state only other skills visited gets -inf.
    Returns [num_skills, n_states].
    """
    counts = visitation_counts(world, paths)
    total = counts.sum(axis=0)
    num_skills = len(paths)
    posterior = np.where(total > 0, counts / np.maximum(total, 1.0), 1.0 / num_skills)
    with np.errstate(divide="ignore"):  # log 0 = -inf is Eq. 3's exact value, not an accident
        return np.log(posterior) + np.log(num_skills)


# ---------------------------------------------------------------------------------------------------
# The perfect RND (Sec. 3.2): error 0 on the skill's own path, r elsewhere
# ---------------------------------------------------------------------------------------------------
def perfect_rnd_errors(world: GridWorld, paths, rnd_error: float = 1.0) -> np.ndarray:
    """Eq. 8: error[j, s] = 0 if state s is on skill j's current path, rnd_error (r > 0) otherwise."""
    errors = np.full((len(paths), world.n_states), float(rnd_error))
    for skill, path in enumerate(paths):
        errors[skill, list(path)] = 0.0
    return errors


def soft_min_reward(errors_of_others, alpha: float) -> np.ndarray:
    """Eq. 7: -log( (1/(N-1)) sum_{j != i} exp(-alpha * e_j) ), reducing axis 0 (the other skills).

    Written as a log-sum-exp so that a large alpha * e_j does not underflow exp to 0 and the log to -inf.
    It lies between alpha * min_j e_j and alpha * min_j e_j + log(N-1), and below alpha * mean_j e_j.
    """
    scaled = -alpha * np.asarray(errors_of_others, dtype=float)
    top = scaled.max(axis=0)
    return -top - np.log(np.exp(scaled - top).mean(axis=0))


def check_rest_parameters(alpha: float = 1.0, rnd_error: float = 1.0):
    """Eq. 7 needs a positive temperature alpha, Eq. 8 a positive error r, both finite; raise ValueError otherwise.

    Each is bounded by MAX_ALPHA_OR_R, so that alpha * r, the most a state can pay (plus log(N-1)),
    summed over MAX_HORIZON states is still finite: an infinite return would tie paths that are not
    tied, and an infinite alpha * r makes the log-sum-exp nan.
    """
    if not 0 < alpha <= MAX_ALPHA_OR_R:  # nan fails too
        raise ValueError(f"alpha must be positive and finite (0 < alpha <= {MAX_ALPHA_OR_R:g}), got {alpha}")
    if not 0 < rnd_error <= MAX_ALPHA_OR_R:
        raise ValueError(f"the RND error r must be positive and finite (Eq. 8, 0 < r <= {MAX_ALPHA_OR_R:g}), "
                         f"got {rnd_error}")


def rest_reward(world: GridWorld, paths, skill: int, alpha: float = 1.0, rnd_error: float = 1.0,
                hard_min: bool = False) -> np.ndarray:
    """ReST's reward of each next state for `skill` (0-based) from the OTHER skills' perfect RNDs.

    Eq. 7 (soft minimum, temperature alpha) by default, Eq. 6 (hard minimum) with hard_min=True.
    Skill `skill`'s own RND is left out (j != i), so its own path never changes its reward. Returns [n_states].
    """
    check_rest_parameters(alpha, rnd_error)
    others = np.delete(perfect_rnd_errors(world, paths, rnd_error), skill, axis=0)
    return others.min(axis=0) if hard_min else soft_min_reward(others, alpha)


# ---------------------------------------------------------------------------------------------------
# Exact best responses
# ---------------------------------------------------------------------------------------------------
def path_return(reward: np.ndarray, path) -> float:
    """Undiscounted return of a path: the reward of every next state s_1..s_H (the start earns nothing)."""
    return float(reward[list(path[1:])].sum())


def best_response(world: GridWorld, reward: np.ndarray, incumbent) -> tuple:
    """The legal path with the highest return under `reward` [n_states], found by enumerating all paths.

    A tie keeps the incumbent path, as a policy already optimal has no gradient to leave it (this is
    why skill 2 stays on {0,1,3} in Sec. 3.2); among other tied paths the lexicographically smallest
    wins. Returns within TIE_TOLERANCE of the best count as tied.
    """
    paths = world.legal_paths
    returns = reward[paths[:, 1:]].sum(axis=1)
    best = returns.max()
    if np.isclose(path_return(reward, incumbent), best, rtol=TIE_TOLERANCE, atol=TIE_TOLERANCE):
        return tuple(incumbent)
    first_tied = np.flatnonzero(np.isclose(returns, best, rtol=TIE_TOLERANCE, atol=TIE_TOLERANCE))[0]
    return tuple(int(s) for s in paths[first_tied])


# ---------------------------------------------------------------------------------------------------
# The two training paradigms
# ---------------------------------------------------------------------------------------------------
@dataclass
class Round:
    """One round of training: the reward of each next state each skill maximised, and the paths after."""

    reward: np.ndarray  # [num_skills, n_states]
    paths: tuple


@dataclass
class TrainingResult:
    """Where a paradigm ended: the skills' paths, their coverage, and how it got there."""

    initial: tuple  # the first rollouts
    skills: tuple  # the paths after the last round
    coverage: float
    rounds: int  # rounds run, the last one included (for a fixed point, the round that changed nothing)
    status: str  # "converged" (fixed point), "cycle", or "max_rounds"
    cycle_length: int  # rounds per cycle when status == "cycle", else 0
    history: list  # one Round per round


def check_max_rounds(max_rounds: int):
    """Training runs at least one round; raise ValueError otherwise."""
    if max_rounds < 1:
        raise ValueError(f"max_rounds must be at least 1, got {max_rounds}")


def repeat_rounds(world: GridWorld, init_paths, one_round, max_rounds: int) -> TrainingResult:
    """Apply `one_round` (paths -> (reward, new paths)) until a fixed point, a cycle or max_rounds."""
    initial = paths = check_paths(world, init_paths)
    check_max_rounds(max_rounds)
    seen = {paths: 0}  # paths at the end of each round -> that round; both paradigms are deterministic maps
    history, status, cycle_length = [], "max_rounds", 0
    for round in range(1, max_rounds + 1):
        reward, new_paths = one_round(paths)
        history.append(Round(reward, new_paths))
        unchanged, paths = new_paths == paths, new_paths
        if unchanged:
            status = "converged"
            break
        if paths in seen:
            status, cycle_length = "cycle", round - seen[paths]
            break
        seen[paths] = round
    return TrainingResult(initial, paths, coverage(world, paths), len(history), status, cycle_length, history)


def train_parallel(world: GridWorld, init_paths, max_rounds: int = 100) -> TrainingResult:
    """Sec. 3.1: every skill best-responds at once to a perfect discriminator fit on the previous round."""

    def parallel_round(paths):
        reward = parallel_reward(world, paths)
        return reward, tuple(best_response(world, reward[z], paths[z]) for z in range(len(paths)))

    return repeat_rounds(world, init_paths, parallel_round, max_rounds)


def train_rest(world: GridWorld, init_paths, alpha: float = 1.0, rnd_error: float = 1.0,
               hard_min: bool = False, max_rounds: int = 100) -> TrainingResult:
    """Sec. 3.2, Algorithm 1 with perfect learners: skills best-respond one after another to Eq. 7
    (or Eq. 6), and each skill's RND is refit to its new path before the next skill moves."""
    check_rest_parameters(alpha, rnd_error)

    def recurrent_round(paths):
        paths, reward = list(paths), np.empty((len(paths), world.n_states))
        for skill in range(len(paths)):
            reward[skill] = rest_reward(world, paths, skill, alpha, rnd_error, hard_min)
            paths[skill] = best_response(world, reward[skill], paths[skill])
        return reward, tuple(paths)

    return repeat_rounds(world, init_paths, recurrent_round, max_rounds)


# ---------------------------------------------------------------------------------------------------
# The printed result
# ---------------------------------------------------------------------------------------------------
def format_path(path) -> str:
    return "{" + ",".join(str(s) for s in path) + "}"


def print_training(title: str, result: TrainingResult):
    """The reward each state gives each skill in each round, the best responses, and the outcome."""
    n_states = result.history[0].reward.shape[1]
    print(f"\n{title}")
    print("round  skill  " + "".join(f"{'s=' + str(s):>8}" for s in range(n_states)) + "   path before -> after")
    before = result.initial
    for round, record in enumerate(result.history, start=1):
        for skill, (reward, old, new) in enumerate(zip(record.reward, before, record.paths), start=1):
            cells = "".join(f"{value:>8.3f}" for value in reward)
            print(f"{round if skill == 1 else '':<7}{skill:<7}{cells}   {format_path(old)} -> {format_path(new)}")
        before = record.paths
    skills = ", ".join(f"skill {z} {format_path(p)}" for z, p in enumerate(result.skills, start=1))
    rounds = f"{result.rounds} round" + ("s" if result.rounds > 1 else "")
    ending = {"converged": f"converged after {rounds}",
              "cycle": f"entered a cycle of {result.cycle_length} rounds after {rounds}",
              "max_rounds": f"did not converge in {rounds}"}[result.status]
    visited = len(set().union(*result.skills))
    print(f"{ending}: {skills}; coverage {visited}/{n_states} = {result.coverage:.2f}")


# ---------------------------------------------------------------------------------------------------
# The same world for deep RL: a gymnasium environment (rest.py trains on it)
# ---------------------------------------------------------------------------------------------------
def path_to_actions(world: GridWorld, path) -> list:
    """The actions that walk `path`: for each step the first action in MOVES that makes it (stay first)."""
    actions = []
    for a, b in zip(path, path[1:]):
        moves = [action for action in range(len(MOVES)) if world.move(a, action) == b]
        if not moves:
            raise ValueError(f"no action moves {a}->{b}")
        actions.append(moves[0])
    return actions


class GridWorldEnv(gym.Env):
    """The same world for a deep-RL trainer: Discrete(5) actions (stay, up, down, left, right),
    observation the state index (Discrete) or its one-hot (Box float32), fixed horizon (truncated at
    step `horizon`, never terminated). The reward is always 0: intrinsic rewards are the trainer's job.
    """

    metadata = {"render_modes": []}

    def __init__(self, rows: int, cols: int, horizon: int, start: int = 0, walls=(), observation: str = "index"):
        self.world = GridWorld(rows, cols, start, horizon, frozenset(tuple(wall) for wall in walls))
        if observation not in ("index", "onehot"):
            raise ValueError(f"observation must be 'index' or 'onehot', got {observation!r}")
        self.observation = observation
        n = self.world.n_states
        one_hot = spaces.Box(0.0, 1.0, (n,), np.float32)
        self.observation_space = spaces.Discrete(n) if observation == "index" else one_hot
        self.action_space = spaces.Discrete(len(MOVES))
        self.state, self.steps = start, 0

    def observe(self):
        if self.observation == "index":
            return self.state
        one_hot = np.zeros(self.world.n_states, dtype=np.float32)
        one_hot[self.state] = 1.0
        return one_hot

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.state, self.steps = self.world.start, 0
        return self.observe(), {"state": self.state}

    def step(self, action):
        self.state = self.world.move(self.state, int(action))
        self.steps += 1
        return self.observe(), 0.0, False, self.steps >= self.world.horizon, {"state": self.state}


# Importing this file makes the paper's world, and any other grid, available through gym.make.
if "GridWorld2x2-v0" not in gym.registry:
    gym.register("GridWorld2x2-v0", entry_point=GridWorldEnv, kwargs={"rows": 2, "cols": 2, "horizon": 2})
    gym.register("GridWorld-v0", entry_point=GridWorldEnv)  # needs rows, cols, horizon; start, walls optional


# ---------------------------------------------------------------------------------------------------
# The command line
# ---------------------------------------------------------------------------------------------------
def parse_paths(text: str) -> list:
    """'0,2,3;0,1,3' -> [[0, 2, 3], [0, 1, 3]]."""
    try:
        return [[int(s) for s in path.split(",")] for path in text.split(";")]
    except ValueError:
        raise ValueError(f"malformed --init {text!r}: expected paths like '0,2,3;0,1,3'") from None


def parse_walls(text: str) -> frozenset:
    """'0-1,2-3' -> {(0, 1), (2, 3)}; '' -> no walls."""
    walls = [wall.split("-") for wall in text.split(",") if wall.strip()]
    try:
        if any(len(wall) != 2 for wall in walls):
            raise ValueError
        return frozenset((int(a), int(b)) for a, b in walls)
    except ValueError:
        raise ValueError(f"malformed --walls {text!r}: expected pairs like '0-1,2-3'") from None


class OneLineArgumentParser(argparse.ArgumentParser):
    """argparse, but a usage error is one line on stderr (exit status 2), like the file's own errors."""

    def error(self, message):
        print(f"gridworld.py: error: {message}", file=sys.stderr)
        sys.exit(2)


def main(argv=None):
    parser = OneLineArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--rows", type=int, default=2, help=f"grid rows (rows * cols at most {MAX_STATES:,})")
    parser.add_argument("--cols", type=int, default=2, help=f"grid columns (rows * cols at most {MAX_STATES:,})")
    parser.add_argument("--start", type=int, default=0, help="start state (row-major index, 0..rows*cols-1)")
    parser.add_argument("--horizon", type=int, default=2,
                        help=f"moves per rollout, 1..{MAX_HORIZON}; a path has horizon+1 states, and the world "
                             f"at most {MAX_PATHS:,} legal paths")
    parser.add_argument("--walls", default="", help="walls between neighbouring states, e.g. '0-1,2-3'")
    parser.add_argument("--init", default=None,
                        help="first rollouts, one path per skill, e.g. '0,2,3;0,1,3' (the default, and required "
                             "unless the world is the paper's 2x2 one)")
    parser.add_argument("--alpha", type=float, default=1.0,
                        help=f"temperature of Eq. 7, 0 < alpha <= {MAX_ALPHA_OR_R:g}")
    parser.add_argument("--rnd-error", type=float, default=1.0,
                        help=f"the perfect RND's error r off its skill's path (Eq. 8), 0 < r <= {MAX_ALPHA_OR_R:g}")
    parser.add_argument("--hard-min", action="store_true", help="ReST with the hard minimum of Eq. 6 instead of Eq. 7")
    parser.add_argument("--max-rounds", type=int, default=100, help="give up after this many rounds (>= 1)")
    parser.add_argument("--json", action="store_true", help="print one JSON object instead of the table")
    args = parser.parse_args(argv)

    def check(flag, call):
        """Run a library call; its ValueError becomes one line that names `flag`, unless it already does
        (the parsers' messages do)."""
        try:
            return call()
        except ValueError as error:
            parser.error(str(error) if flag in str(error) else f"argument {flag}: {error}")

    # The library's own checks, flag by flag, before any path is listed. Each GridWorld call leaves the
    # other fields at the paper's values, which suit any grid, so its error is about that flag.
    check("--rows/--cols", lambda: GridWorld(args.rows, args.cols))
    check("--start", lambda: GridWorld(args.rows, args.cols, start=args.start))
    check("--horizon", lambda: GridWorld(args.rows, args.cols, horizon=args.horizon))
    world = check("--walls", lambda: GridWorld(args.rows, args.cols, args.start, args.horizon,
                                               parse_walls(args.walls)))
    check("--alpha", lambda: check_rest_parameters(alpha=args.alpha))
    check("--rnd-error", lambda: check_rest_parameters(rnd_error=args.rnd_error))
    check("--max-rounds", lambda: check_max_rounds(args.max_rounds))
    check("--horizon", lambda: world.num_paths)
    if args.init is None and world != GridWorld():
        parser.error("--init is required unless the world is the paper's 2x2 example")
    init = PAPER_INIT if args.init is None else check("--init", lambda: check_paths(world, parse_paths(args.init)))
    parallel = train_parallel(world, init, args.max_rounds)
    rest = train_rest(world, init, args.alpha, args.rnd_error, args.hard_min, args.max_rounds)

    if args.json:
        print(json.dumps({name: {"skills": [list(p) for p in result.skills], "coverage": result.coverage,
                                 "rounds": result.rounds, "status": result.status}
                          for name, result in (("parallel", parallel), ("rest", rest))}))
        return

    print(f"Grid world, {world.rows}x{world.cols}, states numbered row-major:")
    for row in range(world.rows):
        print("  " + " ".join(f"{row * world.cols + col:>2}" for col in range(world.cols)))
    walls = ", ".join(f"{a}-{b}" for a, b in sorted(world.walls)) or "none"
    print(f"start {world.start}, horizon {world.horizon}, walls {walls}, {len(init)} skills")
    print("initial skills: " + ", ".join(f"skill {z} {format_path(p)}" for z, p in enumerate(init, start=1)))
    print_training("Parallel paradigm (Sec. 3.1): perfect discriminator, reward log q(z|s) - log p(z) (Eq. 3)",
                   parallel)
    reward_name = "min_j e_j (Eq. 6)" if args.hard_min else f"soft min (Eq. 7), alpha {args.alpha:g}"
    print_training(f"ReST (Sec. 3.2): perfect RND (Eq. 8), r {args.rnd_error:g}, reward {reward_name}", rest)


if __name__ == "__main__":
    main()
