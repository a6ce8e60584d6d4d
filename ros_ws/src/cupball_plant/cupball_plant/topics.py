"""Topic names of the cupball graph (no ROS import: the recording reader uses them too)."""

NAMESPACE = "/cupball"
CLOCK_TOPIC = "/clock"
STATE_TOPIC = f"{NAMESPACE}/plant/state"
OBSERVATION_TOPIC = f"{NAMESPACE}/sensor/observation"
ESTIMATE_TOPIC = f"{NAMESPACE}/estimator/estimate"
COMMAND_TOPIC = f"{NAMESPACE}/controller/command"
LOOP_TOPICS = (STATE_TOPIC, OBSERVATION_TOPIC, ESTIMATE_TOPIC, COMMAND_TOPIC)
