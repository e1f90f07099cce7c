"""hybridfocus.sim"""

# synthetic underwater survey (issue 4)
from .underwater import SEABED_TEXTURES, SURVEY_OBJECTS, SurveyConfig, SurveyFrame, UnderwaterSurvey, make_survey  # noqa: E402

# TurtleBot3 world (semantic mapping); appended exports
from .turtlebot import (  # noqa: E402
    RPI_CAMERA,
    WAFFLE_PI_CAMERA_HEIGHT_M,
    WAFFLE_PI_MOUNT,
    Lds01Model,
    SimFrame,
    SimObject,
    TurtleBotSim,
    TurtleBotWorld,
    default_drive,
    default_world,
    scripted_drive,
    simulate_scan,
)
from .turtlebot_eval import evaluate_landmarks  # noqa: E402

# reef surveys: a second, independently written underwater generator; appended exports
from .reef import REEF_ENTRIES, REEF_OBJECTS, REEF_PATHS, REEF_SEABEDS, ReefConfig, ReefFrame, ReefSurvey, make_reef_survey  # noqa: E402
