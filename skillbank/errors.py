"""Named exceptions of skillbank, so callers can tell bad input from bugs."""


class SkillbankError(Exception):
    """Base class of every error skillbank raises on purpose."""


class PlanError(SkillbankError):
    """A session plan is malformed or asks for something impossible.

    The message names the plan file and the offending field.
    """

    def __init__(self, plan: str, field: str, problem: str):
        self.plan, self.field, self.problem = plan, field, problem
        super().__init__(f"{plan}: {field}: {problem}")


class UnreachableError(SkillbankError):
    """A TCP target lies outside what the FR3 can reach with its joint limits."""


class RecordingError(SkillbankError):
    """A recording cannot be read: the message names the file and what is wrong."""

    def __init__(self, path, problem: str):
        self.path, self.problem = str(path), problem
        super().__init__(f"{path}: {problem}")


class PrimitiveError(SkillbankError):
    """A skill's movement primitive cannot be made or run (templates without a direction in
    the base frame, too few samples, a size or duration that is not positive)."""


class ProgramError(SkillbankError):
    """A task program cannot be executed: the message names the step (index and skill; none
    when the program as a whole is malformed) and why; ``limit`` names the limit it breaks
    (tcp_speed, tcp_acceleration, reach, joint_speed) when it breaks one."""

    def __init__(self, step: int | None, skill: str | None, problem: str, limit: str | None = None):
        self.step, self.skill, self.problem, self.limit = step, skill, problem, limit
        super().__init__(f"step {step} ({skill}): {problem}" if step is not None else f"program: {problem}")
