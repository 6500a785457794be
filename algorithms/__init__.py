"""The vision system under test (sees images, the rig and the TargetModel only). Later issues."""
