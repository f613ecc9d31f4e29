from sb3_actsafe.actsafe.actsafe import ActSafe
from sb3_actsafe.actsafe.policies import ActSafePolicy

MlpPolicy = ActSafePolicy

__all__ = ["ActSafe", "ActSafePolicy", "MlpPolicy"]
