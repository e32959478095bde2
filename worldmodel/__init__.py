"""worldmodel: a flow-matching video model conditioned on rendered robot and scene streams."""

from worldmodel.errors import WorldModelError

__all__ = ["WorldModelError"]
