from sb3_actsafe.actsafe.actsafe import FLAT_SETTINGS, ActSafe, group_policy_settings
from sb3_actsafe.actsafe.policies import ActSafePolicy

MlpPolicy = ActSafePolicy

__all__ = ["FLAT_SETTINGS", "ActSafe", "ActSafePolicy", "MlpPolicy", "group_policy_settings"]
